"""Exact running sums of doubles, so that a mean or a root mean square computed
as a run goes does not depend on how its rows were split into chunks (each rounds once), and
an exact percentile of a run's values in bounded memory (:class:`Percentile`)."""

from __future__ import annotations

import math
import tempfile
from fractions import Fraction
from typing import BinaryIO

import numpy as np

#: A double is m 2^e with m < 1 of 53 bits and e >= -1073: summed as integers of 2^-_OFFSET.
_OFFSET = 1074 + 53
_HALF = 26  # a 53-bit mantissa as two integers of at most 27 bits: sums of 2^37 fit in 64


class ExactSum:
    """The exact sum of every value added (per column of a 2-D input): ``mean`` rounds once,
    however the values came in."""

    def __init__(self, columns: int = 1) -> None:
        self.totals = [0] * columns
        self.count = 0
        self.special = [0.0] * columns  # NaN or inf once one was added

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, float)
        x = x.reshape(x.shape[0], -1) if x.ndim > 1 else x[:, None]
        self.count += x.shape[0]
        for c in range(x.shape[1]):
            self._add_column(c, x[:, c])

    def _add_column(self, c: int, values: np.ndarray) -> None:
        finite = np.isfinite(values)
        if not finite.all():
            bad = values[~finite]
            self.special[c] = self.special[c] + float(bad.sum())
            values = values[finite]
        negative = values < 0
        self.totals[c] += _exact(values[~negative]) - _exact(-values[negative])

    def mean(self) -> list[float]:
        """Per column: the mean, correctly rounded (NaN with no values; NaN or inf when one
        was added)."""
        if self.count == 0:
            return [math.nan] * len(self.totals)
        return [
            special
            if special != 0.0 or math.isnan(special)
            else float(Fraction(total, self.count << _OFFSET))
            for total, special in zip(self.totals, self.special)
        ]


def _exact(values: np.ndarray) -> int:
    """The sum of finite non-negative ``values``, exactly, in units of 2^-_OFFSET."""
    if values.size == 0:
        return 0
    mantissa, exponent = np.frexp(values)
    whole = (mantissa * 2.0**53).astype(np.uint64)
    order = np.argsort(exponent, kind="stable")
    exponent, whole = exponent[order], whole[order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(exponent)) + 1])
    high = np.add.reduceat(whole >> np.uint64(_HALF), starts)
    low = np.add.reduceat(whole & np.uint64((1 << _HALF) - 1), starts)
    total = 0
    for e, hi, lo in zip(exponent[starts].tolist(), high.tolist(), low.tolist()):
        total += ((hi << _HALF) + lo) << (e - 53 + _OFFSET)
    return total


class ExactSquares(ExactSum):
    """The exact sum of squares of every value added (per column of a 2-D input), so that a
    root mean square does not depend on how the values came in: ``rms`` rounds once."""

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, float)
        super().add(x * x)

    def rms(self) -> list[float]:
        """Per column: the square root of the mean square (NaN with no values)."""
        return [math.sqrt(m) for m in self.mean()]


#: Values a :class:`Percentile` keeps in memory (1 MB) before it spills them to a file.
IN_MEMORY = 1 << 17
#: Values read from the file at a time (8 MB) by the selection.
READ = 1 << 20
_DIGIT = 16  # bits of a key the selection settles per pass over the values


class Percentile:
    """Every value added, for the percentile ``numpy.percentile`` (linear) of all of them
    would give, bit for bit: in memory up to :data:`IN_MEMORY` values (numpy itself computes
    it), past that in a temporary file of 8 bytes a value, from which the two order statistics
    the interpolation needs are selected exactly (a radix selection on their bit patterns,
    :data:`READ` values at a time) and interpolated as numpy does."""

    def __init__(self, in_memory: int = IN_MEMORY) -> None:
        self.in_memory = in_memory
        self.parts: list[np.ndarray] = []
        self.kept = 0
        self.count = 0
        self.nan = False
        self.file: BinaryIO | None = None

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, float).ravel()
        self.count += x.size
        self.nan = self.nan or bool(np.isnan(x).any())
        self.parts.append(x.copy())
        self.kept += x.size
        if self.kept > self.in_memory:
            if self.file is None:
                self.file = tempfile.TemporaryFile(prefix="iiobs-percentile-")
            for part in self.parts:
                part.tofile(self.file)
            self.parts, self.kept = [], 0

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0 to 100) of every value added (NaN with none, or when one
        was NaN, as numpy)."""
        if self.file is None:
            values = np.concatenate(self.parts) if self.parts else np.zeros(0)
            return float(np.percentile(values, q)) if values.size else math.nan
        if self.nan:
            return math.nan
        # numpy's linear method: the virtual index (n - 1) q / 100, its floor and the next
        virtual = (self.count - 1) * (q / 100)
        previous = math.floor(virtual)
        a = self._select(previous)
        b = self._select(min(previous + 1, self.count - 1))
        gamma = virtual - previous
        difference = b - a
        return b - difference * (1 - gamma) if gamma >= 0.5 else a + difference * gamma

    def close(self) -> None:
        """Forget the values (the file is removed)."""
        if self.file is not None:
            self.file.close()
        self.file, self.parts, self.kept = None, [], 0

    def _chunks(self):
        """The values' sortable keys, a bounded chunk at a time: the file's, then memory's."""
        assert self.file is not None
        self.file.seek(0)
        while (chunk := np.fromfile(self.file, np.float64, READ)).size:
            yield _keys(chunk)
        for part in self.parts:
            yield _keys(part)

    def _select(self, rank: int) -> float:
        """The value of 0-based ``rank`` in ascending order."""
        prefix, shift = 0, 64
        while shift > 0:
            shift -= _DIGIT
            counts = np.zeros(1 << _DIGIT, np.int64)
            for keys in self._chunks():
                if shift + _DIGIT < 64:
                    keys = keys[(keys >> np.uint64(shift + _DIGIT)) == np.uint64(prefix)]
                digits = (keys >> np.uint64(shift)) & np.uint64((1 << _DIGIT) - 1)
                counts += np.bincount(digits.astype(np.intp), minlength=1 << _DIGIT)
            below = np.cumsum(counts)
            digit = int(np.searchsorted(below, rank, side="right"))
            rank -= int(below[digit - 1]) if digit else 0
            prefix = (prefix << _DIGIT) | digit
        return float(_value(np.array([prefix], np.uint64))[0])


def _keys(x: np.ndarray) -> np.ndarray:
    """Doubles as unsigned integers in the same order (negative ones' bits flipped, the sign
    bit set on the others)."""
    bits = x.view(np.uint64)
    negative = (bits >> np.uint64(63)).astype(bool)
    return np.where(negative, ~bits, bits | np.uint64(1 << 63))


def _value(keys: np.ndarray) -> np.ndarray:
    """The doubles of :func:`_keys`."""
    positive = (keys >> np.uint64(63)).astype(bool)
    return np.where(positive, keys & ~np.uint64(1 << 63), ~keys).view(np.float64)
