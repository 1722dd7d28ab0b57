"""An arm's joint sensors as an estimator and a controller see them (see :class:`SensorSpec`).

Random numbers are drawn in blocks from one seeded generator per arm, so a run is the same for
the same seed whatever else happens, and a step costs a few array operations.
"""

from __future__ import annotations

import numpy as np

from .config import SensorSpec


class JointSensor:
    """Position and torque readings of one arm under ``spec``, one sample per control tick.

    :meth:`start` takes the first reading; then at each tick :meth:`read` samples the positions
    (returns the interval to tell the estimator, or None for a dropped sample) and
    :meth:`torque` measures the torque applied over the interval that starts there.
    """

    BLOCK = 1024

    def __init__(self, spec: SensorSpec, nv: int, control_dt: float,
                 rng: np.random.Generator) -> None:
        self.spec, self.nv, self.control_dt = spec, int(nv), float(control_dt)
        self._rng = rng
        self.scale = 1.0 + rng.uniform(-spec.torque_scale_error, spec.torque_scale_error, nv)
        self.bias = rng.uniform(-spec.torque_bias, spec.torque_bias, nv)
        self._quantum = spec.step
        # Keeps sample instants in order: an interval is at least 0.1 control periods.
        self._clip = 0.45 * self.control_dt
        self._p_drop = spec.drop_probability
        self._p_miss = spec.drop_probability + spec.stale_probability
        self._measured = spec.timestamps == "measured"
        self.y = np.zeros(self.nv)
        self._u = np.zeros(self.nv)
        self._row = self.BLOCK
        self._last_instant = self._last_tick = 0.0
        self.samples = self.stale = self.dropped = 0

    def _next_row(self) -> int:
        self._row += 1
        if self._row >= self.BLOCK:
            s, n, b, rng = self.spec, self.nv, self.BLOCK, self._rng
            self._pos_noise = s.position_noise * rng.standard_normal((b, n))
            self._tau_noise = s.torque_noise * rng.standard_normal((b, n))
            self._delta = np.clip(s.timing_jitter * rng.standard_normal(b), -self._clip,
                                  self._clip)
            self._event = rng.random(b)
            self._row = 0
        return self._row

    def _sample(self, q: np.ndarray, v: np.ndarray, delta: float, row: int) -> None:
        y = self.y
        np.multiply(v, delta, out=y)
        y += q
        y += self._pos_noise[row]
        if self._quantum > 0:
            y /= self._quantum
            np.round(y, out=y)
            y *= self._quantum

    def start(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The reading at t = 0 (noise and quantization, no jitter): the estimators' y0."""
        self._sample(q, v, 0.0, self._next_row())
        return self.y

    def read(self, t: float, q: np.ndarray, v: np.ndarray) -> float | None:
        """Sample the true (q, v) at control time ``t`` into :attr:`y`; return the interval (s)
        since the last delivered sample as the estimator is told it, or None if this sample is
        dropped (:attr:`y` keeps the previous reading)."""
        row = self._next_row()
        event = self._event[row]
        if event < self._p_drop:
            self.dropped += 1
            return None
        delta = float(self._delta[row])
        self.samples += 1
        if event < self._p_miss:
            self.stale += 1  # the reading repeats exactly, under a new time stamp
        else:
            self._sample(q, v, delta, row)
        instant = t + delta
        dt = instant - self._last_instant if self._measured else t - self._last_tick
        self._last_instant, self._last_tick = instant, t
        return dt

    def torque(self, u: np.ndarray) -> np.ndarray:
        """The measured torque (N m) for the applied ``u`` at this tick: scale, bias, noise."""
        out = self._u
        np.multiply(self.scale, u, out=out)
        out += self.bias
        out += self._tau_noise[self._row]
        return out

    def stats(self) -> dict:
        total = self.samples + self.dropped
        return {"samples": self.samples, "stale": self.stale, "dropped": self.dropped,
                "stale_fraction": self.stale / total if total else 0.0,
                "dropped_fraction": self.dropped / total if total else 0.0,
                "torque_scale": self.scale.tolist(), "torque_bias": self.bias.tolist()}
