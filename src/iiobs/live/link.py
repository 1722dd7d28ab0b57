"""A side's UDP socket: bound to its own address (loopback unless told otherwise), sending to
its peer, taking datagrams only from the peer's address and session, counting the rest."""

from __future__ import annotations

import select
import socket
import struct
import time
from collections import Counter
from collections.abc import Iterator

from ..errors import ConfigError
from .packet import Packet, PacketError, decode

#: Counters of dropped datagrams, by reason (the timing report lists them in this order).
DROPS = ("malformed", "version", "foreign", "sender", "unexpected", "duplicate", "out_of_range")
#: Linux's SO_TIMESTAMPNS (also its control message's type): the kernel stamps each datagram's
#: arrival (CLOCK_REALTIME), so that a latency does not include the wait for the next step.
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TIMESPEC = struct.Struct("qq")


def address(host: str, port: int, what: str) -> tuple[str, int]:
    """(IPv4 address, port) of ``host``, or a ConfigError naming ``what``."""
    if not 0 < port < 65536:
        raise ConfigError(f"{what}: port {port} is not in 1..65535")
    try:
        return socket.gethostbyname(host), port
    except OSError as exc:
        raise ConfigError(f"{what}: cannot resolve host {host!r} ({exc})") from None


class Link:
    """Non-blocking UDP between this side (``bind``) and its ``peer``; ``session`` None takes
    the peer's first (see :mod:`iiobs.live.handshake`)."""

    def __init__(
        self,
        bind: tuple[str, int],
        peer: tuple[str, int] | None,
        session: int | None,
        what: str,
        peer_host_only: bool = False,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(bind)
        except OSError as exc:
            self.sock.close()
            raise ConfigError(
                f"{what}: cannot bind UDP {bind[0]}:{bind[1]} ({exc.strerror})"
            ) from None
        # a control step's burst must not overflow the receive queue while the loop computes
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.setblocking(False)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
            self.kernel_stamps = True
        except OSError:  # another system: arrivals stamped when read
            self.kernel_stamps = False
        self._realtime_minus_monotonic = time.time_ns() - time.monotonic_ns()
        self.peer, self.session, self.what = peer, session, what
        self._host_only = peer_host_only
        self.drops: Counter[str] = Counter()
        self.send_errors = 0

    def close(self) -> None:
        self.sock.close()

    def send(self, data: bytes | bytearray) -> None:
        """To the peer; a refused or failed send is counted, never raised (the peer may be
        gone: the silence is what detects that)."""
        if self.peer is None:
            return
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            self.send_errors += 1

    def send_to(self, data: bytes | bytearray, where: tuple[str, int]) -> None:
        """To another address than the peer's (a monitor); failures counted."""
        try:
            self.sock.sendto(data, where)
        except OSError:
            self.send_errors += 1

    def receive(self, timeout: float = 0.0) -> Iterator[tuple[Packet, int]]:
        """Every datagram waiting (after up to ``timeout`` s for the first), decoded, with
        its arrival on the monotonic clock (ns; the kernel's stamp where it gives one); the
        others counted in :attr:`drops`."""
        if timeout > 0 and not select.select([self.sock], [], [], timeout)[0]:
            return
        while True:
            try:
                data, ancillary, _, sender = self.sock.recvmsg(65536, 64)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error of an earlier send (peer gone): not a datagram
                self.send_errors += 1
                continue
            arrival = time.monotonic_ns()
            for level, kind, raw in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(raw) >= 16:
                    sec, nsec = _TIMESPEC.unpack_from(raw)
                    arrival = sec * 1_000_000_000 + nsec - self._realtime_minus_monotonic
            if self.peer is not None and (
                sender[0] != self.peer[0] or (not self._host_only and sender[1] != self.peer[1])
            ):
                self.drops["sender"] += 1
                continue
            try:
                packet = decode(data, self.session)
            except PacketError as exc:
                self.drops[exc.reason] += 1
                continue
            yield packet, arrival

    def drop_counts(self) -> dict[str, int]:
        return {reason: int(self.drops[reason]) for reason in DROPS}
