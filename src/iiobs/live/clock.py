"""Wall-clock pacing of a control loop and the peers' clock offset.

Both use ``time.monotonic_ns`` (CLOCK_MONOTONIC): what ``time.sleep`` (clock_nanosleep) waits
on, and what a packet's send time is stamped with.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from ..errors import ConfigError
from .options import PACING

#: Hybrid pacing's busy-wait before each deadline (ns): above the kernel's 50 us timer slack
#: and a sleep's usual wake-up latency.
SPIN_NS = 200_000


@dataclass
class Pacer:
    """Waits for deadline ``k`` at ``epoch_ns + k period_ns``."""

    epoch_ns: int
    period_ns: int
    mode: str = "hybrid"

    def __post_init__(self) -> None:
        if self.mode not in PACING:
            raise ConfigError(f"pacing must be one of {', '.join(PACING)}, got {self.mode!r}")

    def deadline(self, k: int) -> int:
        return self.epoch_ns + k * self.period_ns

    def wait(self, k: int) -> int:
        """Return at (or, when already late, right after) deadline k: the clock then (ns)."""
        target = self.epoch_ns + k * self.period_ns
        now = time.monotonic_ns()
        if self.mode != "spin":
            early = target - now - (SPIN_NS if self.mode == "hybrid" else 0)
            if early > 0:
                time.sleep(early * 1e-9)
                now = time.monotonic_ns()
        while now < target:
            now = time.monotonic_ns()
        return now


@dataclass(frozen=True)
class ClockOffset:
    """The master's clock minus the slave's (ns), from the exchange with the smallest round
    trip (ns): its error is at most half that round trip (NTP's bound)."""

    offset_ns: float
    round_trip_ns: float
    samples: int

    def as_dict(self) -> dict:
        return {
            "offset_ns": self.offset_ns,
            "round_trip_ns": self.round_trip_ns,
            "error_bound_ns": 0.5 * self.round_trip_ns,
            "samples": self.samples,
        }


def offset_from(exchanges: list[tuple[int, int, int, int]]) -> ClockOffset:
    """The offset from ping exchanges (t1 slave sends, t2 master receives, t3 master answers,
    t4 slave receives; each on its sender's or receiver's clock, ns)."""
    if not exchanges:
        raise ConfigError("no clock exchange with the master completed")
    best = min(exchanges, key=lambda e: (e[3] - e[0]) - (e[2] - e[1]))
    t1, t2, t3, t4 = best
    return ClockOffset(0.5 * ((t2 - t1) + (t3 - t4)), float((t4 - t1) - (t3 - t2)), len(exchanges))
