"""An external operator for ``iiobs live --operator-port PORT`` (or ``iiobs serve master
--operator-port PORT``): sends the human's force on the master's end effector as OPERATOR
datagrams, here a sinusoid along y at 1 kHz, as a haptic device's driver would.

    python examples/operator_sender.py --port 47120 --seconds 40

Only the standard library: the format is the whole contract (iiobs/live/packet.py). A C++
or ROS 2 node sends the same 60 bytes: the 36-byte header, then three float64 (N, world).
"""

from __future__ import annotations

import argparse
import math
import socket
import struct
import time

# magic, version, kind, role, flags, payload length, reserved, session, seq, send time (ns)
HEADER = struct.Struct("<4sBBBBHHQqq")
VERSION, OPERATOR, OPERATOR_ROLE = 1, 7, 2


def datagram(seq: int, force: tuple[float, float, float]) -> bytes:
    head = HEADER.pack(
        b"IIOB", VERSION, OPERATOR, OPERATOR_ROLE, 0, 3, 0, 0, seq, time.monotonic_ns()
    )
    return head + struct.pack("<3d", *force)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1", help="the master's address")
    parser.add_argument("--port", type=int, required=True, help="the master's --operator-port")
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--rate", type=float, default=1000.0, help="datagrams per second")
    parser.add_argument("--amplitude", type=float, default=4.0, help="N")
    parser.add_argument("--offset", type=float, default=1.0, help="N")
    parser.add_argument("--frequency", type=float, default=0.025, help="Hz")
    args = parser.parse_args()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.monotonic()
    period = 1.0 / args.rate
    seq = 0
    while (t := time.monotonic() - start) < args.seconds:
        fy = args.offset + args.amplitude * math.sin(2 * math.pi * args.frequency * t)
        sock.sendto(datagram(seq, (0.0, fy, 0.0)), (args.host, args.port))
        seq += 1
        time.sleep(max(0.0, start + seq * period - time.monotonic()))


if __name__ == "__main__":
    main()
