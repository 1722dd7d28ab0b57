"""A side's UDP socket: bound to its own address (loopback unless told otherwise), sending its
messages to its peer, numbered and authenticated (:mod:`.auth`), and taking only the peer's:
from its address, of its session, with a MAC this side's key gives and a counter not taken
before; the rest counted by reason."""

from __future__ import annotations

import select
import socket
import struct
import time
from collections import Counter
from collections.abc import Iterator

from ..errors import ConfigError
from .auth import ReplayWindow, SessionKeys
from .packet import Kind, Packet, PacketError, decode, encode

#: Counters of dropped datagrams, by reason (the timing report lists them in this order).
DROPS = (
    "malformed",
    "version",
    "foreign",
    "sender",
    "unauthenticated",
    "forged",
    "unverifiable",
    "replayed",
    "unexpected",
    "duplicate",
    "out_of_range",
    "expired",
)
#: The reasons that say the peer speaks another version or holds another key (or none): at
#: start-up a few of them from the peer's address, and nothing it sent taken, refuse it.
MISMATCH = ("version", "unauthenticated", "forged", "unverifiable")
#: Room for the largest datagram a side takes (a STATE of 1000 joints).
DATAGRAM_BYTES = 1 << 14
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
    """Non-blocking UDP between this side (``bind``, sending as ``role``) and its ``peer``;
    ``session`` None takes any (a slave learns the master's, see :mod:`iiobs.live.handshake`);
    ``keys`` None: this side has no key, and sends and takes datagrams without a MAC."""

    def __init__(
        self,
        bind: tuple[str, int],
        peer: tuple[str, int] | None,
        session: int | None,
        what: str,
        role: int = 0,
        keys: SessionKeys | None = None,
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
        #: the sessions taken (None: any); the master's start-up takes 0 too
        self.accepts: tuple[int, ...] | None = None if session is None else (session,)
        self.role, self.keys = role, keys
        self._host_only = peer_host_only
        self.drops: Counter[str] = Counter()
        #: why the last datagram of each reason was dropped
        self.why: dict[str, str] = {}
        self.send_errors = 0
        #: datagrams taken from the peer (decoded, authenticated, not replays)
        self.taken = 0
        self.counter = 0
        # one sender's counters: a link without a peer (a view) hears two
        self._window = ReplayWindow() if peer is not None else None
        self._buffer = bytearray(DATAGRAM_BYTES)
        self._view = memoryview(self._buffer)

    def next_counter(self) -> int:
        """The counter of this side's next datagram (1, 2, 3, ...)."""
        self.counter += 1
        return self.counter

    def session_key(self) -> bytes | None:
        """The key of this link's session (of session 0 before it has one), None without keys."""
        return None if self.keys is None else self.keys.of(self.session or 0)

    def message(self, kind: Kind, seq: int, payload=(), flags: int = 0) -> bytes:
        """One of this side's datagrams: numbered, stamped now, authenticated."""
        return encode(
            kind,
            self.role,
            self.session or 0,
            seq,
            time.monotonic_ns(),
            payload,
            flags,
            self.next_counter(),
            self.session_key(),
        )

    def send_message(self, kind: Kind, seq: int, payload=(), flags: int = 0) -> None:
        self.send(self.message(kind, seq, payload, flags))

    def mismatch(self) -> str | None:
        """Why the peer cannot be this side's, once nothing it sent has been taken and three
        of its datagrams were refused for their version or MAC; None otherwise."""
        if self.taken or sum(self.drops[r] for r in MISMATCH) < 3:
            return None
        reason = max(MISMATCH, key=lambda r: self.drops[r])
        return {
            "version": f"speaks {self.why.get('version', 'another version of the datagrams')}",
            "unauthenticated": "sends datagrams without a MAC and this side has a key: give "
            "both sides the same --key file",
            "forged": "authenticates with another key (its MACs are not this side's): give "
            "both sides the same --key file",
            "unverifiable": "authenticates its datagrams and this side has no key: give both "
            "sides the same --key file",
        }[reason]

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
        others counted in :attr:`drops`. A packet's payload is a view of the link's buffer,
        valid until the next one is read."""
        if timeout > 0 and not select.select([self.sock], [], [], timeout)[0]:
            return
        while True:
            try:
                size, ancillary, _, sender = self.sock.recvmsg_into([self._buffer], 64)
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
                packet = decode(self._view[:size], self.accepts, self.keys)
            except PacketError as exc:
                self.drops[exc.reason] += 1
                self.why[exc.reason] = str(exc)
                continue
            if self._window is not None and not self._window.take(packet.counter):
                self.drops["replayed"] += 1
                continue
            self.taken += 1
            yield packet, arrival

    def drop_counts(self) -> dict[str, int]:
        return {reason: int(self.drops[reason]) for reason in DROPS}
