"""Time-varying communication delays (paper A1): a profile gives d(t) (s) with 0 <= d(t) <= dbar
and t - d(t) non-decreasing (a signal never arrives before one sent earlier). The channels that
apply them are in :mod:`iiobs.teleop.channel`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError

#: Samples of d a profile's check evaluates at a time.
CHECK_BLOCK = 1 << 16


class DelayProfile:
    """d(t) in seconds; subclasses set ``dbar``, validate themselves on construction, and give
    d either for an array of times (:meth:`values`, as the built-in profiles do) or for one
    time (``__call__``)."""

    @property
    def dbar(self) -> float:
        """The largest delay (s): the bound Eq. 14 is checked with."""
        raise NotImplementedError

    def __call__(self, t: float) -> float:
        if type(self).values is DelayProfile.values:
            raise NotImplementedError(f"{type(self).__name__} defines neither __call__ nor values")
        return float(self.values(np.array([float(t)]))[0])

    def values(self, ts: np.ndarray) -> np.ndarray:
        """d at each of the times ``ts`` (s): the engine's delays for a chunk of steps."""
        return np.array([self(t) for t in ts], float)

    def check(self, duration: float, dt: float = 1e-3) -> None:
        """Sample d every ``dt`` on [0, duration] and raise, saying where, if A1 or causality
        fails (a block of samples at a time: an hour's run is 3.6 million)."""
        n = math.ceil((duration + dt / 2) / dt)  # np.arange(0, duration + dt / 2, dt)'s
        before: tuple[float, float] | None = None  # the last sample checked: t, t - d(t)
        for start in range(0, n, CHECK_BLOCK):
            ts = np.arange(start, min(start + CHECK_BLOCK, n)) * dt
            ds = self.values(ts)
            bad = np.flatnonzero((ds < -1e-12) | (ds > self.dbar + 1e-12) | ~np.isfinite(ds))
            if bad.size:
                i = bad[0]
                raise ConfigError(
                    f"{self.describe()}: d({ts[i]:.4g} s) = {ds[i]:.6g} s is outside [0, dbar "
                    f"= {self.dbar:.6g}]"
                )
            arrival = ts - ds
            if before is not None:
                ts, arrival = np.r_[before[0], ts], np.r_[before[1], arrival]
            back = np.flatnonzero(np.diff(arrival) < -1e-12)
            if back.size:
                i = back[0]
                raise ConfigError(
                    f"{self.describe()}: t - d(t) runs backwards between t = {ts[i]:.4g} s and "
                    f"{ts[i + 1]:.4g} s (d grows faster than time)"
                )
            before = (float(ts[-1]), float(arrival[-1]))

    def describe(self) -> str:
        return type(self).__name__


def _positive(name: str, value: float, allow_zero: bool = True) -> float:
    ok = value >= 0 if allow_zero else value > 0
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
        rule = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"delay {name} must be a finite number {rule}, got {value!r}")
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
            raise ConfigError(
                f"{self.describe()}: amplitude {self.amplitude} > mean {self.mean} makes d < 0"
            )
        slope = 2 * math.pi * self.frequency_hz * self.amplitude
        if slope > 1.0:
            raise ConfigError(
                f"{self.describe()}: max d'(t) = 2 pi f A = {slope:.3g} > 1, so t - d(t) "
                "runs backwards"
            )

    @property
    def dbar(self) -> float:
        return self.mean + self.amplitude

    def values(self, ts: np.ndarray) -> np.ndarray:
        return self.mean + self.amplitude * np.sin(
            2 * math.pi * self.frequency_hz * np.asarray(ts, float) + self.phase
        )

    def describe(self) -> str:
        return (
            f"sinusoidal delay {self.mean} + {self.amplitude} sin(2 pi {self.frequency_hz} t"
            f" + {self.phase}) s"
        )


class JitterDelay(DelayProfile):
    """Bounded, smooth random delay: mean + amplitude * (normalised sum of ``components``
    sinusoids with seeded random frequencies up to ``bandwidth_hz`` and phases).

    |d - mean| <= amplitude always, and |d'| <= 2 pi bandwidth amplitude, which must be < 1 so
    that t - d(t) never runs backwards.
    """

    def __init__(
        self,
        mean: float,
        amplitude: float,
        bandwidth_hz: float = 2.0,
        components: int = 6,
        seed: int = 0,
    ) -> None:
        self.mean = _positive("mean", mean)
        self.amplitude = _positive("amplitude", amplitude)
        self.bandwidth_hz = _positive("bandwidth_hz", bandwidth_hz, allow_zero=False)
        if self.amplitude > self.mean:
            raise ConfigError(f"jitter delay: amplitude {amplitude} > mean {mean} would make d < 0")
        slope = 2 * math.pi * self.bandwidth_hz * self.amplitude
        if slope >= 1.0:
            raise ConfigError(
                f"jitter delay: 2 pi bandwidth amplitude = {slope:.3g} >= 1, so t - d(t) "
                "could run backwards; lower the bandwidth or the amplitude"
            )
        if not (isinstance(components, int) and components >= 1):
            raise ConfigError(
                f"jitter delay: components must be a positive integer, got {components!r}"
            )
        rng = np.random.default_rng(seed)
        self._w = 2 * math.pi * rng.uniform(0.1, 1.0, components) * self.bandwidth_hz
        self._phase = rng.uniform(0, 2 * math.pi, components)
        weights = rng.uniform(0.2, 1.0, components)
        self._a = self.amplitude * weights / weights.sum()
        self.seed = seed

    @property
    def dbar(self) -> float:
        return self.mean + self.amplitude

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
            raise ConfigError(f"{name}: times and delays must be equal-length 1-D lists")
        for i in range(t.size):
            if not (math.isfinite(t[i]) and math.isfinite(d[i])):
                raise ConfigError(f"{name}: point {i + 1} ({t[i]}, {d[i]}) is not finite")
            if d[i] < 0:
                raise ConfigError(
                    f"{name}: point {i + 1}: delay {d[i]} s at t = {t[i]} s is negative"
                )
            if i and t[i] <= t[i - 1]:
                raise ConfigError(
                    f"{name}: point {i + 1}: times must increase ({t[i - 1]} then {t[i]})"
                )
            if i and d[i] - d[i - 1] > t[i] - t[i - 1]:
                raise ConfigError(
                    f"{name}: between t = {t[i - 1]} s and {t[i]} s the delay grows faster than "
                    "time, so t - d(t) runs backwards"
                )
        self._t, self._d = t, d
        self._dbar = float(d.max())

    @property
    def dbar(self) -> float:
        return self._dbar

    @classmethod
    def from_csv(cls, path: str | Path) -> TraceDelay:
        """Read rows ``time, delay`` (seconds); a header row is skipped."""
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"{path}: no such delay trace file")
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
                    raise ConfigError(
                        f"{path}:{lineno}: expected 'time, delay' numbers, got {row!r}"
                    ) from None
                times.append(t)
                delays.append(d)
        if not times:
            raise ConfigError(f"{path}: no (time, delay) rows")
        return cls(times, delays, name=str(path))

    def values(self, ts: np.ndarray) -> np.ndarray:
        return np.interp(ts, self._t, self._d)

    def describe(self) -> str:
        return self.name
