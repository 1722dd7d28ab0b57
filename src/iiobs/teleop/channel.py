"""The one-way links of the delayed position exchange: an ideal delay channel and a lossy,
reordering packet channel (the engine's ``Channel``, iiobs/native/components.cpp).

Ideal: ``send(t, x)`` at the sender, ``receive(t)`` = x(t - d(t)) at the receiver, linearly
interpolated, the initial value before the first sample; only the samples a later receive can
still need are kept. A sample sent out of time order (a live network reorders) is put in order
among them; one older than all of them is refused.

Packet: a packet sent at t_s arrives at t_s + d(t_s) + j, with j a per-packet jitter uniform in
[0, jitter], unless the Gilbert-Elliott process loses it: a two-state Markov chain, every packet
lost in the bad state, none in the good one, with P(bad -> good) = 1 / B and P(good -> bad) =
L / (1 - L) / B for the loss fraction L and mean burst B, so that the stationary loss is L and
bursts are geometric with mean B (B = 1: independent losses instead). The receiver holds the
newest packet (by send time) it has received: one that arrives after a newer one is discarded,
as a real teleoperation receiver does with sequence numbers. With no loss and no jitter this is
the ideal channel zero-order held with the delay taken at the sender, so the ideal preset keeps
the ideal channel.

Random numbers come from the channel's generator, one loss and one jitter uniform per packet, in
blocks (``fill``): the engine fills one block per chunk of control steps.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, EngineError
from ..native import Native
from ..realism.config import BLOCK, ChannelSpec
from .delay import DelayProfile


class DelayChannel:
    """An ideal one-way link under delay ``profile`` (see the module docstring)."""

    kind = "delay_channel"

    def __init__(self, profile: DelayProfile, initial) -> None:
        if not isinstance(profile, DelayProfile):
            raise ConfigError(f"profile must be a DelayProfile, got {type(profile).__name__}")
        self.profile = profile
        self.initial = np.array(initial, float).ravel()
        self.nv = self.initial.size
        self.native = Native(self.kind, self.nv)
        self.native.set(initial=self.initial, last_delay=profile.values(np.zeros(1))[0])
        self._lib = self.native.lib
        # values are copied through arrays whose addresses are taken once, not at each send
        self._in, self._out = np.empty(self.nv), np.empty(self.nv)
        self._in_ptr, self._out_ptr = self._in.ctypes.data, self._out.ctypes.data

    @property
    def last_delay(self) -> float:
        """The delay (s) of the value last received."""
        return self.native.get("last_delay")

    def __len__(self) -> int:
        return int(self._lib.channel_length(self.native.ptr))

    def fill(self, times: np.ndarray) -> None:
        """Delays for the control steps at ``times`` (s), row by row (the engine's chunk of at
        most :data:`BLOCK` steps)."""
        if self.native.view("delay").size != BLOCK:
            self._lib.channel_rows(self.native.ptr, BLOCK)
        self.native.view("delay")[: times.size] = self.profile.values(times)

    def send(self, t: float, value) -> None:
        """Send ``value`` at ``t`` (s)."""
        if not self.deliver(t, value, 0.0):
            raise ConfigError(
                f"channel: a sample at t = {t} s is no newer than every sample the channel "
                "keeps, or repeats a time"
            )

    def deliver(
        self, t: float, value, delay: float, loss_u: float = 1.0, jitter_u: float = 0.0
    ) -> bool:
        """Send ``value`` at ``t`` (s) with the delay (s) and the loss and jitter uniforms
        given (what the engine draws for that step: a live side passes them for a reading
        that came over the network). False: an ideal channel refused it (older than every
        sample it keeps, or a repeated time)."""
        self._in[:] = value
        refused = self._lib.channel_send(
            self.native.ptr, float(t), self._in_ptr, float(delay), float(loss_u), float(jitter_u)
        )
        return refused == 0

    def needed_steps(
        self, dt: float, delays: np.ndarray, jitter_us: np.ndarray, first: int = 0
    ) -> np.ndarray:
        """Per send step k = ``first``, ``first`` + 1, ... (``delays`` and ``jitter_us``: that
        step's delay and jitter uniform), the first control step (of ``dt``) whose received
        value uses that reading (the engine's arrival rule). An ideal channel's answer looks at
        later steps' delays: past the last one given it is ``first`` + their number."""
        delays, jitter_us = (np.ascontiguousarray(x, float) for x in (delays, jitter_us))
        out = np.empty(delays.size, np.int64)
        self._lib.channel_needed(
            self.native.ptr,
            int(first),
            delays.size,
            float(dt),
            delays.ctypes.data,
            jitter_us.ctypes.data,
            out.ctypes.data,
        )
        return out

    def receive(self, t: float) -> np.ndarray:
        """The signal as seen at ``t``. Returns a fresh array."""
        d = float(self.profile.values(np.array([float(t)]))[0])
        if self._lib.channel_receive(self.native.ptr, float(t), d, self._out_ptr):
            raise ConfigError(f"channel: t - d(t) went back in time at t = {t} s")
        return self._out.copy()


class PacketChannel(DelayChannel):
    """A one-way packet link (see the module docstring): ``send(t, x)`` at the sender,
    ``receive(t)`` the newest packet arrived by t (the ``initial`` value before any);
    ``last_delay`` is the age t - t_send of the value returned. Statistics: the age (the
    effective delay) and the hold, how long the receiver has kept the packet it uses."""

    kind = "packet_channel"

    def __init__(
        self, profile: DelayProfile, initial, spec: ChannelSpec, rng: np.random.Generator
    ) -> None:
        super().__init__(profile, initial)
        self.spec, self._rng = spec, rng
        # the chain's first state: bad with the stationary probability (never, if independent)
        bad = bool(rng.random() < spec.loss) and spec.burst != 1.0
        self.native.set(loss=spec.loss, burst=spec.burst, jitter=spec.jitter, bad=float(bad))
        self._row = self._rows = 0

    def fill(self, times: np.ndarray) -> None:
        """Delays for the control steps at ``times`` and the loss and jitter uniforms of the
        next :data:`BLOCK` packets."""
        super().fill(times)
        self._loss_u, self._jitter_u = self.native.view("loss_u"), self.native.view("jitter_u")
        self._rng.random(out=self._loss_u)
        self._rng.random(out=self._jitter_u)

    def send(self, t: float, value) -> None:
        if self._row >= self._rows:
            self.fill(np.zeros(0))
            self._row, self._rows = 0, BLOCK
        loss_u = float(self._loss_u[self._row])
        jitter_u = float(self._jitter_u[self._row])
        self._row += 1
        d = float(self.profile.values(np.array([float(t)]))[0])
        self.deliver(t, value, d, loss_u, jitter_u)

    def receive(self, t: float) -> np.ndarray:
        self._lib.channel_receive(self.native.ptr, float(t), 0.0, self._out_ptr)
        return self._out.copy()

    def stats(self) -> dict:
        """Loss, burst and hold statistics (for ``metrics.json``)."""
        g = self.native.get
        sent, lost = g("sent"), g("lost")
        bursts = g("bursts") + (1 if g("burst_now") else 0)
        burst_total = g("burst_total") + g("burst_now")
        queries = g("queries")
        return {
            "sent": int(sent),
            "lost": int(lost),
            "loss_fraction": lost / sent if sent else 0.0,
            "mean_burst": burst_total / bursts if bursts else 0.0,
            "reordered_discarded": int(g("reordered")),
            "age_mean_s": g("age_sum") / queries if queries else None,
            "age_max_s": g("age_max"),
            "hold_max_s": g("hold_max"),
        }


def make_channel(
    profile: DelayProfile, initial, spec: ChannelSpec | None, rng: np.random.Generator | None
) -> DelayChannel:
    """The ideal channel when ``spec`` is None or ideal, else a packet channel."""
    if spec is None or spec.is_ideal:
        return DelayChannel(profile, initial)
    if rng is None:
        raise EngineError("a packet channel needs its random generator")
    return PacketChannel(profile, initial, spec, rng)
