"""Lossy, reordering packet channels for the delayed position exchange.

A packet sent at t_s arrives at t_s + d(t_s) + j, with d the channel's delay profile and j a
per-packet jitter uniform in [0, jitter]; it is lost with the Gilbert-Elliott process below.
The receiver holds the newest packet (by send time) it has received: a packet that arrives
after a newer one is discarded, as a real teleoperation receiver does with sequence numbers.
With no loss and no jitter this is the ideal channel of :class:`iiobs.DelayChannel` but
zero-order held and with the delay taken at the sender, so the ideal preset keeps that one.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ..delay import DelayProfile
from ..errors import IiobsError
from .config import ChannelSpec


class GilbertElliott:
    """Packet loss: a two-state Markov chain, every packet lost in the bad state, none in the
    good one. From the asked loss fraction L and mean burst length B: P(bad -> good) = 1 / B,
    P(good -> bad) = L / (1 - L) / B, so the stationary loss is L and bursts are geometric with
    mean B. B = 1 is independent (Bernoulli) loss instead, which this chain cannot express."""

    BLOCK = 4096

    def __init__(self, loss: float, burst: float, rng: np.random.Generator) -> None:
        ChannelSpec(loss=loss, burst=burst)  # validates
        self.loss, self.burst, self._rng = float(loss), float(burst), rng
        self._independent = burst == 1.0
        self._p_recover = 1.0 / burst
        self._p_fail = loss / (1.0 - loss) / burst
        self._bad = bool(rng.random() < loss) and not self._independent
        self._u = np.empty(0)
        self._i = 0

    def lost(self) -> bool:
        """Whether the next packet is lost."""
        if self._i >= self._u.size:
            self._u = self._rng.random(self.BLOCK)
            self._i = 0
        u = self._u[self._i]
        self._i += 1
        if self._independent:
            return bool(u < self.loss)
        if self._bad:
            self._bad = not u < self._p_recover
        else:
            self._bad = bool(u < self._p_fail)
        return self._bad


class PacketChannel:
    """A one-way packet link: ``send(t, x)`` at the sender, ``receive(t)`` the newest packet
    arrived by t (the ``initial`` value before any). Same interface as :class:`DelayChannel`;
    ``last_delay`` is the age t - t_send of the value returned. Statistics: the age (the
    effective delay) and the hold, how long the receiver has kept the packet it uses."""

    def __init__(self, profile: DelayProfile, initial, spec: ChannelSpec,
                 rng: np.random.Generator) -> None:
        if not isinstance(profile, DelayProfile):
            raise IiobsError(f"profile must be a DelayProfile, got {type(profile).__name__}")
        self.profile, self.spec = profile, spec
        self._loss = GilbertElliott(spec.loss, spec.burst, rng)
        self._rng = rng
        self._jitter = np.empty(0)
        self._j = 0
        self._queue: list[tuple[float, float, int, np.ndarray]] = []
        self._value = np.array(initial, float)
        self._sent_at = -math.inf
        self._seq = 0
        self.last_delay = profile(0.0)
        self.sent = self.lost = self.reordered = 0
        self._burst, self._bursts, self._burst_total = 0, 0, 0
        self._age_sum, self._age_max, self._received_queries = 0.0, 0.0, 0
        self._accepted_at, self._hold_max = 0.0, 0.0

    def _next_jitter(self) -> float:
        if self.spec.jitter == 0:
            return 0.0
        if self._j >= self._jitter.size:
            self._jitter = self.spec.jitter * self._rng.random(GilbertElliott.BLOCK)
            self._j = 0
        self._j += 1
        return float(self._jitter[self._j - 1])

    def send(self, t: float, value) -> None:
        self.sent += 1
        if self._loss.lost():
            self.lost += 1
            self._burst += 1
            return
        if self._burst:
            self._bursts += 1
            self._burst_total += self._burst
            self._burst = 0
        arrival = t + self.profile(t) + self._next_jitter()
        self._seq += 1
        heapq.heappush(self._queue, (arrival, t, self._seq, np.array(value, float)))

    def receive(self, t: float) -> np.ndarray:
        queue = self._queue
        while queue and queue[0][0] <= t:
            _, sent_at, _, value = heapq.heappop(queue)
            if sent_at > self._sent_at:
                self._sent_at, self._value, self._accepted_at = sent_at, value, t
            else:
                self.reordered += 1
        if self._sent_at > -math.inf:
            age = t - self._sent_at
            self.last_delay = age
            self._age_sum += age
            self._received_queries += 1
            self._age_max = max(self._age_max, age)
            self._hold_max = max(self._hold_max, t - self._accepted_at)
        return self._value.copy()

    def stats(self) -> dict:
        """Loss, burst and hold statistics (for ``metrics.json``)."""
        bursts = self._bursts + (1 if self._burst else 0)
        burst_total = self._burst_total + self._burst
        return {
            "sent": self.sent, "lost": self.lost,
            "loss_fraction": self.lost / self.sent if self.sent else 0.0,
            "mean_burst": burst_total / bursts if bursts else 0.0,
            "reordered_discarded": self.reordered,
            "age_mean_s": self._age_sum / self._received_queries if self._received_queries else None,
            "age_max_s": self._age_max,
            "hold_max_s": self._hold_max,
        }
