"""Finite differences through a low-pass filter: the practitioner's default velocity estimate."""

from __future__ import annotations

import math

from ..errors import ConfigError
from .base import NativeEstimator


def check_cutoff(cutoff_hz: float, rate_hz: float, who: str) -> None:
    """A digital low-pass needs 0 < cutoff < Nyquist (rate / 2)."""
    if not cutoff_hz < rate_hz / 2:
        raise ConfigError(
            f"{who}: cutoff {cutoff_hz:g} Hz is at or above the Nyquist frequency "
            f"{rate_hz / 2:g} Hz of a {rate_hz:g} Hz sample rate"
        )


class FiniteDifference(NativeEstimator):
    """Backward difference (y - y_prev) / dt through a low-pass filter of ``cutoff_hz``.

    ``order = 1``: a first-order lag, discretised exactly for each sample's own dt (so it is
    right for irregular samples too); ``cutoff_hz = None``: no filter. ``order = 2``: a
    second-order Butterworth (bilinear, prewarped, as ``scipy.signal.butter``) at ``rate_hz``
    (default: the rate of the first sample's dt), run as a biquad per joint, starting in its
    steady state at xh0. A digital filter has one design rate: irregular samples are filtered
    as if regular.
    """

    def __init__(
        self, nv: int, cutoff_hz: float | None = 50.0, order: int = 1, rate_hz: float | None = None
    ) -> None:
        if cutoff_hz is not None and not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
            raise ConfigError(
                f"finite difference: cutoff_hz must be positive (or None), got {cutoff_hz!r}"
            )
        if order not in (1, 2):
            raise ConfigError(f"finite difference: order must be 1 or 2, got {order!r}")
        if order == 2 and cutoff_hz is None:
            raise ConfigError("finite difference: a second-order filter needs a cutoff")
        if rate_hz is not None:
            if not (rate_hz > 0 and math.isfinite(rate_hz)):
                raise ConfigError(f"finite difference: rate_hz must be positive, got {rate_hz!r}")
            if cutoff_hz is not None:
                check_cutoff(cutoff_hz, rate_hz, "finite difference")
        self.name = "finite_difference" if order == 1 else "finite_difference_bw2"
        self.kind = "finite_difference" if order == 1 else "butterworth"
        super().__init__(nv)
        self.cutoff_hz, self.order, self.rate_hz = cutoff_hz, order, rate_hz
        self.native.set(
            cutoff_hz=math.nan if cutoff_hz is None else cutoff_hz,
            rate_hz=math.nan if rate_hz is None else rate_hz,
        )

    def failure_message(self, code: int, y, dt) -> str:
        return f"finite difference: cannot design its filter for dt = {dt}"

    def _fail(self, code: int, y, u, dt) -> None:
        if self.order == 2 and self.cutoff_hz is not None and dt is not None and dt > 0:
            check_cutoff(self.cutoff_hz, 1.0 / dt, "finite difference")
        super()._fail(code, y, u, dt)
