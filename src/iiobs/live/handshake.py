"""Start-up of a live run: the slave measures the clock offset against the master (ping
exchanges, NTP's formula), then the master names a start epoch on its clock and each side
converts it to its own.

master                         slave
  <-------------- PING ----------- t1, the slave's run (every 10 ms until answered, PINGS)
t2, t3 ----------- PONG ---------> t4
  <-------------- READY ---------- offset, round trip    (every 10 ms until START)
  ---------------- START --------> epoch = START's send time + lead (master's clock)

A PING whose run (nv, control period, steps) is not the master's is answered by a BYE with
the fault flag and the master's run: both sides stop with one line naming both.
"""

from __future__ import annotations

import random
import time

from ..errors import ConfigError
from .clock import ClockOffset, offset_from
from .link import Link
from .packet import FAULT, MASTER, SLAVE, Kind, encode

#: Ping exchanges the offset is estimated from.
PINGS = 32
#: Seconds between a slave's repeated PINGs (before the master answers) and READYs.
RETRY_S = 0.01


class PeerLost(ConfigError):
    """The peer did not answer at start-up."""


def new_session() -> int:
    """A random session number (never 0, which means: take the master's)."""
    return random.SystemRandom().randrange(1, 1 << 63)


def _describe(run: tuple) -> str:
    nv, dt, steps = run
    return f"{int(nv)} joints at {1 / dt:g} Hz for {int(steps)} steps"


def master_start(
    link: Link, run: tuple[int, float, int], lead_s: float, timeout_s: float
) -> tuple[int, ClockOffset]:
    """Answer the slave's pings, and its READY with START: the start epoch (this clock, ns)
    and the slave's offset estimate. A slave that does not know the session (0) is given it;
    one whose ``run`` (nv, control period in s, control steps) is not this one is refused, on
    both sides, in one line."""
    session = link.session
    assert session
    link.session = None  # until the start, 0 is accepted too
    try:
        return _master_start(link, session, run, lead_s, timeout_s)
    finally:
        link.session = session


def _master_start(link: Link, session: int, run: tuple, lead_s: float, timeout_s: float):
    give_up = time.monotonic_ns() + int(timeout_s * 1e9)
    epoch: int | None = None
    offset = None
    while True:
        now = time.monotonic_ns()
        if epoch is not None and now >= epoch - 2_000_000:
            assert offset is not None
            return epoch, offset
        if epoch is None and now > give_up:
            raise PeerLost(
                f"no slave at {link.peer[0]}:{link.peer[1]} within {timeout_s:g} s"
                if link.peer
                else "no slave"
            )
        wait = 0.005 if epoch is None else min(0.005, max(epoch - 2_000_000 - now, 0) * 1e-9)
        for packet, arrival in link.receive(timeout=wait):
            if packet.session not in (0, session):
                link.drops["foreign"] += 1
                continue
            if packet.role != SLAVE:
                link.drops["unexpected"] += 1
                continue
            if packet.kind == Kind.PING:
                if tuple(packet.payload) != tuple(float(x) for x in run):
                    refusal = encode(Kind.BYE, MASTER, session, 0, time.monotonic_ns(), run, FAULT)
                    link.send(refusal)
                    where = f" at {link.peer[0]}:{link.peer[1]}" if link.peer else ""
                    raise ConfigError(
                        f"the slave{where} runs another scenario: "
                        f"{_describe(tuple(packet.payload)) if packet.payload.size == 3 else '?'}"
                        f", the master {_describe(run)}"
                    )
                sent = time.monotonic_ns()
                link.send(
                    encode(Kind.PONG, MASTER, session, packet.sent_ns, sent, [sent - arrival])
                )
            elif packet.kind == Kind.READY and packet.payload.size == 2:
                sent = time.monotonic_ns()
                if epoch is None:
                    epoch = sent + int(lead_s * 1e9)
                    offset = ClockOffset(float(packet.payload[0]), float(packet.payload[1]), PINGS)
                link.send(encode(Kind.START, MASTER, session, 0, sent, [epoch - sent]))
            else:
                link.drops["unexpected"] += 1


def slave_start(
    link: Link, run: tuple[int, float, int], timeout_s: float
) -> tuple[int, ClockOffset]:
    """Ping the master with this side's ``run`` (nv, control period in s, control steps),
    then READY until START: the start epoch (this clock, ns) and the offset (master minus
    slave). A slave without a session takes the master's."""
    give_up = time.monotonic_ns() + int(timeout_s * 1e9)
    exchanges: list[tuple[int, int, int, int]] = []
    offset: ClockOffset | None = None
    next_send = 0
    while True:
        now = time.monotonic_ns()
        if now > give_up:
            where = f"{link.peer[0]}:{link.peer[1]}" if link.peer else "its address"
            raise PeerLost(f"no master at {where} within {timeout_s:g} s")
        if now >= next_send:
            if offset is None:
                link.send(encode(Kind.PING, SLAVE, link.session or 0, 0, time.monotonic_ns(), run))
            else:
                ready = [offset.offset_ns, offset.round_trip_ns]
                link.send(encode(Kind.READY, SLAVE, link.session or 0, 0, now, ready))
            # repeat only when unanswered: each PONG below sends the next PING at once
            next_send = now + int(RETRY_S * 1e9)
        for packet, arrival in link.receive(timeout=0.002):
            if packet.role != MASTER:
                link.drops["unexpected"] += 1
                continue
            if link.session is None:
                link.session = packet.session
            if packet.kind == Kind.PONG and offset is None and packet.payload.size == 1:
                t3 = packet.sent_ns
                exchanges.append((packet.seq, t3 - int(packet.payload[0]), t3, arrival))
                if len(exchanges) >= PINGS:
                    offset = offset_from(exchanges)
                next_send = 0
            elif packet.kind == Kind.START and offset is not None and packet.payload.size == 1:
                epoch_master = packet.sent_ns + int(packet.payload[0])
                return int(epoch_master - offset.offset_ns), offset
            elif packet.kind == Kind.BYE and packet.flags & FAULT and packet.payload.size == 3:
                where = f" at {link.peer[0]}:{link.peer[1]}" if link.peer else ""
                raise ConfigError(
                    f"the master{where} runs another scenario: {_describe(tuple(packet.payload))}"
                    f", the slave {_describe(run)}"
                )
            elif packet.kind != Kind.PONG:
                link.drops["unexpected"] += 1
