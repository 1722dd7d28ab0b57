"""Time-varying communication delays (paper A1) and the channels that apply them.

A profile gives d(t) (s) with 0 <= d(t) <= dbar and t - d(t) non-decreasing (a signal never
arrives before one sent earlier). A channel stores timestamped samples and returns the signal as
seen at time t, i.e. at t - d(t), linearly interpolated, holding its initial value before the
first sample.
"""

from __future__ import annotations

import csv
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import IiobsError


class DelayProfile:
    """d(t) in seconds; subclasses set ``dbar`` and validate themselves on construction."""

    dbar: float

    def __call__(self, t: float) -> float:
        raise NotImplementedError

    def values(self, ts: np.ndarray) -> np.ndarray:
        """d at each of the times ``ts`` (s): the compiled loop's delays for a block of steps."""
        return np.array([self(t) for t in ts], float)

    def check(self, duration: float, dt: float = 1e-3) -> None:
        """Sample d on [0, duration] and raise, saying where, if A1 or causality fails."""
        ts = np.arange(0.0, duration + dt / 2, dt)
        ds = np.array([self(t) for t in ts])
        bad = np.flatnonzero((ds < -1e-12) | (ds > self.dbar + 1e-12) | ~np.isfinite(ds))
        if bad.size:
            i = bad[0]
            raise IiobsError(
                f"{self.describe()}: d({ts[i]:.4g} s) = {ds[i]:.6g} s is outside [0, dbar = "
                f"{self.dbar:.6g}]"
            )
        arrival = ts - ds
        back = np.flatnonzero(np.diff(arrival) < -1e-12)
        if back.size:
            i = back[0]
            raise IiobsError(
                f"{self.describe()}: t - d(t) runs backwards between t = {ts[i]:.4g} s and "
                f"{ts[i + 1]:.4g} s (d grows faster than time)"
            )

    def describe(self) -> str:
        return type(self).__name__


def _positive(name: str, value: float, allow_zero: bool = True) -> float:
    ok = value >= 0 if allow_zero else value > 0
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
        rule = ">= 0" if allow_zero else "> 0"
        raise IiobsError(f"delay {name} must be a finite number {rule}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ConstantDelay(DelayProfile):
    """d(t) = delay."""

    delay: float

    def __post_init__(self) -> None:
        _positive("delay", self.delay)

    @property
    def dbar(self) -> float:
        return self.delay

    def __call__(self, t: float) -> float:
        return self.delay

    def values(self, ts: np.ndarray) -> np.ndarray:
        return np.full(len(ts), self.delay)

    def describe(self) -> str:
        return f"constant delay {self.delay} s"


@dataclass(frozen=True)
class SinusoidalDelay(DelayProfile):
    """d(t) = mean + amplitude sin(2 pi frequency t + phase); the paper's Section V profiles are
    mean = amplitude = dbar / 2 at 0.5 Hz."""

    mean: float
    amplitude: float
    frequency_hz: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        _positive("mean", self.mean)
        _positive("amplitude", self.amplitude)
        _positive("frequency_hz", self.frequency_hz)
        if self.amplitude > self.mean:
            raise IiobsError(
                f"{self.describe()}: amplitude {self.amplitude} > mean {self.mean} makes d < 0"
            )
        slope = 2 * math.pi * self.frequency_hz * self.amplitude
        if slope > 1.0:
            raise IiobsError(
                f"{self.describe()}: max d'(t) = 2 pi f A = {slope:.3g} > 1, so t - d(t) "
                "runs backwards"
            )

    @property
    def dbar(self) -> float:
        return self.mean + self.amplitude

    def __call__(self, t: float) -> float:
        return self.mean + self.amplitude * math.sin(
            2 * math.pi * self.frequency_hz * t + self.phase
        )

    def values(self, ts: np.ndarray) -> np.ndarray:
        return self.mean + self.amplitude * np.sin(
            2 * math.pi * self.frequency_hz * np.asarray(ts, float) + self.phase)

    def describe(self) -> str:
        return (f"sinusoidal delay {self.mean} + {self.amplitude} sin(2 pi {self.frequency_hz} t"
                f" + {self.phase}) s")


class JitterDelay(DelayProfile):
    """Bounded, smooth random delay: mean + amplitude * (normalised sum of ``components``
    sinusoids with seeded random frequencies up to ``bandwidth_hz`` and phases).

    |d - mean| <= amplitude always, and |d'| <= 2 pi bandwidth amplitude, which must be < 1 so
    that t - d(t) never runs backwards.
    """

    def __init__(self, mean: float, amplitude: float, bandwidth_hz: float = 2.0,
                 components: int = 6, seed: int = 0) -> None:
        self.mean = _positive("mean", mean)
        self.amplitude = _positive("amplitude", amplitude)
        self.bandwidth_hz = _positive("bandwidth_hz", bandwidth_hz, allow_zero=False)
        if self.amplitude > self.mean:
            raise IiobsError(
                f"jitter delay: amplitude {amplitude} > mean {mean} would make d < 0"
            )
        slope = 2 * math.pi * self.bandwidth_hz * self.amplitude
        if slope >= 1.0:
            raise IiobsError(
                f"jitter delay: 2 pi bandwidth amplitude = {slope:.3g} >= 1, so t - d(t) "
                "could run backwards; lower the bandwidth or the amplitude"
            )
        if not (isinstance(components, int) and components >= 1):
            raise IiobsError(f"jitter delay: components must be a positive integer, got {components!r}")
        rng = np.random.default_rng(seed)
        self._w = 2 * math.pi * rng.uniform(0.1, 1.0, components) * self.bandwidth_hz
        self._phase = rng.uniform(0, 2 * math.pi, components)
        weights = rng.uniform(0.2, 1.0, components)
        self._a = self.amplitude * weights / weights.sum()
        self.seed = seed

    @property
    def dbar(self) -> float:
        return self.mean + self.amplitude

    def __call__(self, t: float) -> float:
        return self.mean + float(self._a @ np.sin(self._w * t + self._phase))

    def values(self, ts: np.ndarray) -> np.ndarray:
        return self.mean + np.sin(np.outer(ts, self._w) + self._phase) @ self._a

    def describe(self) -> str:
        return f"jitter delay {self.mean} +/- {self.amplitude} s (seed {self.seed})"


class TraceDelay(DelayProfile):
    """A recorded delay trace: (time, delay) points, linearly interpolated, held at the ends."""

    def __init__(self, times, delays, name: str = "delay trace") -> None:
        self.name = name
        t = np.asarray(times, float)
        d = np.asarray(delays, float)
        if t.ndim != 1 or t.shape != d.shape or t.size < 1:
            raise IiobsError(f"{name}: times and delays must be equal-length 1-D lists")
        for i in range(t.size):
            if not (math.isfinite(t[i]) and math.isfinite(d[i])):
                raise IiobsError(f"{name}: point {i + 1} ({t[i]}, {d[i]}) is not finite")
            if d[i] < 0:
                raise IiobsError(f"{name}: point {i + 1}: delay {d[i]} s at t = {t[i]} s is negative")
            if i and t[i] <= t[i - 1]:
                raise IiobsError(
                    f"{name}: point {i + 1}: times must increase ({t[i - 1]} then {t[i]})"
                )
            if i and d[i] - d[i - 1] > t[i] - t[i - 1]:
                raise IiobsError(
                    f"{name}: between t = {t[i - 1]} s and {t[i]} s the delay grows faster than "
                    "time, so t - d(t) runs backwards"
                )
        self._t, self._d = t, d
        self.dbar = float(d.max())

    @classmethod
    def from_csv(cls, path: str | Path) -> "TraceDelay":
        """Read rows ``time, delay`` (seconds); a header row is skipped."""
        path = Path(path)
        if not path.is_file():
            raise IiobsError(f"{path}: no such delay trace file")
        times, delays = [], []
        with path.open(newline="") as fh:
            for lineno, row in enumerate(csv.reader(fh), start=1):
                if not row or row[0].strip().startswith("#"):
                    continue
                try:
                    t, d = float(row[0]), float(row[1])
                except (ValueError, IndexError):
                    if lineno == 1:
                        continue  # header
                    raise IiobsError(
                        f"{path}:{lineno}: expected 'time, delay' numbers, got {row!r}"
                    ) from None
                times.append(t)
                delays.append(d)
        if not times:
            raise IiobsError(f"{path}: no (time, delay) rows")
        return cls(times, delays, name=str(path))

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self._t, self._d))

    def values(self, ts: np.ndarray) -> np.ndarray:
        return np.interp(ts, self._t, self._d)

    def describe(self) -> str:
        return self.name


class DelayChannel:
    """A one-way link: ``send(t, x)`` at the sender, ``receive(t)`` = x(t - d(t)) at the receiver.

    Samples are linearly interpolated; before the first sample the ``initial`` value is held,
    after the newest the newest is held. Only samples that a later ``receive`` can still need
    are kept (queries never go back in time), so memory stays bounded on long runs.
    """

    def __init__(self, profile: DelayProfile, initial) -> None:
        if not isinstance(profile, DelayProfile):
            raise IiobsError(f"profile must be a DelayProfile, got {type(profile).__name__}")
        self.profile = profile
        self.initial = np.array(initial, float)
        self._times: deque[float] = deque()
        self._values: deque[np.ndarray] = deque()
        self._last_query = -math.inf
        self.last_delay = profile(0.0)

    def __len__(self) -> int:
        return len(self._times)

    def send(self, t: float, value) -> None:
        if self._times and t <= self._times[-1]:
            raise IiobsError(f"channel: samples must be sent in time order ({t} after "
                             f"{self._times[-1]})")
        self._times.append(float(t))
        self._values.append(np.array(value, float))

    def receive(self, t: float) -> np.ndarray:
        """The signal as seen at ``t``: sent at t - d(t). Returns a fresh array."""
        d = self.profile(t)
        self.last_delay = d
        tq = t - d
        if tq < self._last_query - 1e-12:
            raise IiobsError(
                f"channel: t - d(t) went back in time at t = {t} s ({tq} < {self._last_query})"
            )
        self._last_query = tq
        times, values = self._times, self._values
        while len(times) >= 2 and times[1] <= tq:
            times.popleft()
            values.popleft()
        if not times or tq < times[0]:
            return self.initial.copy()
        if len(times) == 1:
            return values[0].copy()
        t0, t1 = times[0], times[1]
        w = (tq - t0) / (t1 - t0)
        return values[0] + w * (values[1] - values[0])
