"""A live side's watchdogs on its peer, counted in this side's own control steps (as libfranka
counts missed packets): a pause of the whole machine, which stops both sides alike, is no
fault; a peer that stops, freezes, lags or changes its key is.

- **Silence**: no datagram of the peer taken for ``timeout`` (default 20 ms: 20 steps at
  1 kHz, Universal Robots' and libfranka's figure). The first is expected within one round
  trip of the start.
- **Staleness**: the peer's newest STATE older than the scenario's own delay explains, by more
  than ``stale``: at step k, with the newest sample received that of the peer's step n, the
  sample n + 1 is needed (the engine's arrival rule: the channel's delay, and a packet
  channel's jitter, at its send time) at step needed[n + 1]; it is late by k - needed[n + 1]
  steps. A peer that runs behind, or a network that queues, trips it while datagrams still
  come.
"""

from __future__ import annotations

import math
from collections.abc import Callable


class Watchdog:
    """The peer's silence and its samples' staleness at each step (see the module docstring);
    ``needed`` of a send step of the peer (None: not known; for a step before this one, one
    too old to be kept, itself a fault), ``grace_steps`` before the first datagram is due."""

    def __init__(
        self,
        peer: str,
        dt: float,
        timeout: float,
        stale: float,
        needed: Callable[[int], int | None],
        grace_steps: int,
    ) -> None:
        self.peer, self.dt, self.needed = peer, dt, needed
        self.timeout_steps = max(1, math.ceil(timeout / dt - 1e-9))
        self.stale_steps = max(1, math.ceil(stale / dt - 1e-9))
        self.stale = stale
        self.heard_step = grace_steps  # the step a datagram was last taken at
        self.refused_when_heard = 0
        self.newest = -1

    def heard(self, k: int, refused: int) -> None:
        """A datagram of the peer taken at step k (``refused``: the link's refusals for a MAC
        or replay so far)."""
        self.heard_step = max(self.heard_step, k)
        self.refused_when_heard = refused

    def sample(self, seq: int) -> None:
        """A STATE of the peer's step ``seq`` taken."""
        self.newest = max(self.newest, seq)

    def check(self, k: int, refused: int) -> str | None:
        """The fault at step k, in one line, or None; ``refused`` as in :meth:`heard`."""
        silent = k - self.heard_step
        if silent > self.timeout_steps:
            text = f"the {self.peer} was silent for {silent} steps ({silent * self.dt:.3f} s)"
            since = refused - self.refused_when_heard
            if since:
                text += (
                    f"; {since} of its datagrams were refused meanwhile for their MAC or "
                    "counter: has its key changed?"
                )
            return text
        following = self.newest + 1
        needed = self.needed(following)
        if needed is None and following < k:  # a step so old its draws are forgotten
            return (
                f"the {self.peer}'s newest sample (its step {self.newest}) is "
                f"{(k - following) * self.dt:.3f} s old, older than this side keeps"
            )
        if needed is not None:
            late = k - needed
            if late > self.stale_steps:
                return (
                    f"the {self.peer}'s newest sample (its step {self.newest}) is "
                    f"{late * self.dt * 1e3:.0f} ms older than the scenario's delay explains "
                    f"(more than the {self.stale * 1e3:g} ms --stale allows)"
                )
        return None
