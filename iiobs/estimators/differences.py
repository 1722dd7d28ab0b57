"""Finite differences through a low-pass filter: the practitioner's default velocity estimate."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from ..errors import IiobsError
from .base import check_dt, check_vector


def check_cutoff(cutoff_hz: float, rate_hz: float, who: str) -> None:
    """A digital low-pass needs 0 < cutoff < Nyquist (rate / 2)."""
    if not cutoff_hz < rate_hz / 2:
        raise IiobsError(f"{who}: cutoff {cutoff_hz:g} Hz is at or above the Nyquist frequency "
                         f"{rate_hz / 2:g} Hz of a {rate_hz:g} Hz sample rate")


class FiniteDifference:
    """Backward difference (y - y_prev) / dt through a low-pass filter of ``cutoff_hz``.

    ``order = 1``: a first-order lag, discretised exactly for each sample's own dt (so it is
    right for irregular samples too); ``cutoff_hz = None``: no filter. ``order = 2``: a
    second-order Butterworth, its coefficients from ``scipy.signal.butter`` (bilinear, warped)
    at ``rate_hz`` (default: the rate of the first sample's dt), run as a biquad per joint.
    A digital filter has one design rate: irregular samples are filtered as if regular.
    """

    def __init__(self, nv: int, cutoff_hz: float | None = 50.0, order: int = 1,
                 rate_hz: float | None = None) -> None:
        if cutoff_hz is not None and not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
            raise IiobsError(f"finite difference: cutoff_hz must be positive (or None), got "
                             f"{cutoff_hz!r}")
        if order not in (1, 2):
            raise IiobsError(f"finite difference: order must be 1 or 2, got {order!r}")
        if order == 2 and cutoff_hz is None:
            raise IiobsError("finite difference: a second-order filter needs a cutoff")
        if rate_hz is not None:
            if not (rate_hz > 0 and math.isfinite(rate_hz)):
                raise IiobsError(f"finite difference: rate_hz must be positive, got {rate_hz!r}")
            if cutoff_hz is not None:
                check_cutoff(cutoff_hz, rate_hz, "finite difference")
        self.name = "finite_difference" if order == 1 else "finite_difference_bw2"
        self.nv = int(nv)
        self.cutoff_hz, self.order, self.rate_hz = cutoff_hz, order, rate_hz
        self._y = np.zeros(self.nv)
        self._xh = np.zeros(self.nv)
        self._raw = np.zeros(self.nv)
        self._biquad: tuple | None = None
        self._state = np.zeros((2, self.nv))
        self._xh0 = np.zeros(self.nv)

    def reset(self, y0, xh0=None) -> None:
        self._y[:] = check_vector("y0", y0, self.nv)
        self._xh[:] = 0.0 if xh0 is None else check_vector("xh0", xh0, self.nv)
        self._xh0[:] = self._xh
        self._biquad = None
        if self.order == 2 and self.rate_hz is not None:
            self._design(self.rate_hz)

    def _design(self, rate_hz: float) -> None:
        check_cutoff(self.cutoff_hz, rate_hz, "finite difference")
        b, a = signal.butter(2, self.cutoff_hz, fs=rate_hz)
        self._biquad = (b[0], b[1], b[2], a[1], a[2])
        # start in the filter's steady state at xh0 (transposed direct form II)
        self._state[:] = signal.lfilter_zi(b, a)[:, None] * self._xh0

    def step(self, y, u, dt, x_true=None) -> np.ndarray:
        dt = check_dt(dt)
        y = check_vector("y", y, self.nv)
        np.subtract(y, self._y, out=self._raw)
        self._raw /= dt
        self._y[:] = y
        if self.cutoff_hz is None:
            self._xh[:] = self._raw
        elif self.order == 1:
            # Exact discretisation of xh' = 2 pi fc (raw - xh) with raw held over the step.
            a = -math.expm1(-2.0 * math.pi * self.cutoff_hz * dt)
            self._raw -= self._xh
            self._raw *= a
            self._xh += self._raw
        else:
            if self._biquad is None:
                self._design(1.0 / dt)
            b0, b1, b2, a1, a2 = self._biquad
            x, s = self._raw, self._state
            np.multiply(b0, x, out=self._xh)
            self._xh += s[0]
            s[0] = b1 * x - a1 * self._xh + s[1]
            s[1] = b2 * x - a2 * self._xh
        return self._xh

    def compiled_state(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(cutoff (Hz, NaN: no filter), xh, last y) for the compiled loop (iiobs.lockstep),
        which runs the first-order filter only."""
        if self.order != 1:
            return None
        return (math.nan if self.cutoff_hz is None else self.cutoff_hz), self._xh, self._y

    def restore_state(self, xh: np.ndarray, y: np.ndarray) -> None:
        self._xh[:] = xh
        self._y[:] = y

    @property
    def xh(self) -> np.ndarray:
        return self._xh
