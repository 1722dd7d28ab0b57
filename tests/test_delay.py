"""Delay profiles and channels against analytic signals, and every validation error."""

from __future__ import annotations

import math

import numpy as np
import pytest

import iiobs
from iiobs.teleop import (
    ConstantDelay,
    DelayChannel,
    DelayProfile,
    JitterDelay,
    SinusoidalDelay,
    TraceDelay,
)


def stream(channel, signal, dt=1e-3, duration=3.0):
    """Send signal(t) every dt and return (t, received) pairs."""
    out = []
    for k in range(int(duration / dt) + 1):
        t = k * dt
        channel.send(t, [signal(t)])
        out.append((t, channel.receive(t)[0]))
    return out


def test_sinusoidal_delay_returns_the_signal_at_t_minus_d():
    prof = SinusoidalDelay(mean=0.1, amplitude=0.1, frequency_hz=0.5)  # the paper's d_m
    assert prof.dbar == pytest.approx(0.2)
    ch = DelayChannel(prof, initial=[7.0])
    for t, got in stream(ch, math.sin):
        tq = t - prof(t)
        expected = 7.0 if tq < 0 else math.sin(tq)
        assert got == pytest.approx(expected, abs=2e-7)  # linear interpolation at 1 kHz


def test_constant_delay_holds_the_initial_value_then_is_exact_on_ramps():
    ch = DelayChannel(ConstantDelay(0.05), initial=[-1.0])
    for t, got in stream(ch, lambda t: 3.0 * t + 1.0, duration=0.5):
        assert got == pytest.approx(-1.0 if t < 0.05 - 1e-12 else 3.0 * (t - 0.05) + 1.0, abs=1e-9)


def test_channel_memory_stays_bounded():
    ch = DelayChannel(SinusoidalDelay(0.1, 0.1, 0.5), initial=[0.0])
    peak = 0
    for k in range(20000):
        ch.send(k * 1e-3, [k])
        ch.receive(k * 1e-3)
        peak = max(peak, len(ch))
    assert peak <= 0.2 / 1e-3 + 3


def test_jitter_is_bounded_causal_and_seeded():
    a, b = JitterDelay(0.05, 0.03, bandwidth_hz=2.0, seed=4), JitterDelay(0.05, 0.03, 2.0, seed=4)
    ts = np.linspace(0, 30, 30001)
    da = np.array([a(t) for t in ts])
    assert np.array_equal(da, [b(t) for t in ts])
    assert da.min() >= 0.02 - 1e-12 and da.max() <= a.dbar + 1e-12
    assert np.all(np.diff(ts - da) > 0)
    a.check(30.0)
    assert not np.array_equal(da, [JitterDelay(0.05, 0.03, 2.0, seed=5)(t) for t in ts])


def test_trace_from_csv(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("time,delay\n0,0.05\n1,0.15\n2,0.10\n")
    prof = TraceDelay.from_csv(path)
    assert prof.dbar == pytest.approx(0.15)
    assert prof(0.5) == pytest.approx(0.10) and prof(5.0) == pytest.approx(0.10)
    prof.check(3.0)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: SinusoidalDelay(0.1, 0.2, 0.5), "makes d < 0"),
        (lambda: SinusoidalDelay(1.0, 0.5, 1.0), "runs backwards"),
        (lambda: ConstantDelay(-0.1), "delay must be a finite number >= 0"),
        (lambda: JitterDelay(0.2, 0.1, bandwidth_hz=5.0), "could run backwards"),
        (lambda: JitterDelay(0.02, 0.05), "would make d < 0"),
        (lambda: TraceDelay([0, 1], [0.1, -0.1]), "point 2: delay -0.1 s at t = 1.0 s is negative"),
        (lambda: TraceDelay([0, 1, 1], [0.1, 0.1, 0.1]), "point 3: times must increase"),
        (lambda: TraceDelay([0, 0.1], [0.0, 0.5]), "between t = 0.0 s and 0.1 s the delay grows"),
    ],
)
def test_invalid_profiles(make, match):
    with pytest.raises(iiobs.IiobsError, match=match):
        make()


def test_invalid_csv_names_the_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time,delay\n0,0.1\n1,abc\n")
    with pytest.raises(iiobs.IiobsError, match="bad.csv:3: expected 'time, delay'"):
        TraceDelay.from_csv(path)
    with pytest.raises(iiobs.IiobsError, match="no such delay trace"):
        TraceDelay.from_csv(tmp_path / "none.csv")


def test_check_says_where_a_custom_profile_fails():
    class Jumpy(DelayProfile):
        dbar = 0.5

        def __call__(self, t):
            return 0.4 if t >= 1.0 else 0.0

    with pytest.raises(iiobs.IiobsError, match="runs backwards between t = 0.999 s and 1 s"):
        Jumpy().check(2.0)

    class TooLong(DelayProfile):
        dbar = 0.1

        def __call__(self, t):
            return 0.05 + 0.1 * t

    with pytest.raises(iiobs.IiobsError, match=r"d\(0.501 s\) = 0.1001 s is outside"):
        TooLong().check(2.0)


def test_a_long_runs_delays_are_checked_a_block_at_a_time(monkeypatch):
    """The check of an hour's delays holds a block of samples, not 3.6 million; a jump back
    across two blocks is found where it is."""
    import tracemalloc

    from iiobs.teleop import delay

    class Jumpy(DelayProfile):
        dbar = 0.5

        def values(self, ts):
            return np.where(ts >= 1.0, 0.4, 0.0)

    tracemalloc.start()
    try:
        SinusoidalDelay(0.2, 0.1, 0.5).check(3600.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20, peak  # the samples of the whole hour: 29 MB each array
    monkeypatch.setattr(delay, "CHECK_BLOCK", 1000)  # t = 0.999 s and 1 s in two blocks
    with pytest.raises(iiobs.IiobsError, match="runs backwards between t = 0.999 s and 1 s"):
        Jumpy().check(2.0)


def test_a_late_sample_goes_in_time_order_and_a_stale_one_is_refused():
    ch = DelayChannel(ConstantDelay(0.5), [0.0])
    for t, x in ((0.0, 0.0), (1.0, 10.0), (3.0, 30.0), (2.0, 20.0)):  # 2.0 comes late
        ch.send(t, [x])
    assert ch.receive(2.0)[0] == pytest.approx(15.0)  # between 1.0 and 2.0, not 1.0 and 3.0
    assert ch.receive(3.0)[0] == pytest.approx(25.0)
    with pytest.raises(iiobs.IiobsError, match="no newer than every sample"):
        ch.send(1.5, [15.0])  # older than what the channel still keeps (2.0 on)
    with pytest.raises(iiobs.IiobsError, match="repeats a time"):
        ch.send(3.0, [30.0])


def test_channel_refuses_out_of_order_use():
    ch = DelayChannel(ConstantDelay(0.0), [0.0])
    ch.send(1.0, [1.0])
    with pytest.raises(iiobs.IiobsError, match="no newer than every sample"):
        ch.send(0.5, [1.0])
    ch.receive(1.0)
    with pytest.raises(iiobs.IiobsError, match="went back in time"):
        ch.receive(0.5)


def _first_use(make, k: int, delays, jitter_us, dt: float) -> int | None:
    """The first control step at which a channel missing send step k's sample receives
    something else than one that has it: the step whose reading first uses that sample."""
    full, missing = make(), make()
    for j in range(delays.size):
        value = [float(j) ** 2]  # curved: an interpolation across a missing sample shows
        for channel in (full, missing) if j != k else (full,):
            channel.deliver(j * dt, value, delays[j], 1.0, jitter_us[j])
        if full.receive(j * dt)[0] != missing.receive(j * dt)[0]:
            return j
    return None


@pytest.mark.parametrize("kind", ["ideal", "packet"])
def test_the_engine_says_when_a_reading_is_first_used(kind):
    """The arrival rule a live side counts late packets by is the channel's own: checked by
    withholding one sample and seeing when the received value first changes."""
    from iiobs.realism import ChannelSpec
    from iiobs.teleop import PacketChannel

    dt, steps = 1e-3, 400
    profile = SinusoidalDelay(mean=0.02, amplitude=0.015, frequency_hz=0.5)
    delays = profile.values(np.arange(steps) * dt)
    # jitter below a step and a slow delay: packets arrive in order, none is discarded
    spec = ChannelSpec(jitter=0.4 * dt)
    jitter_us = np.random.default_rng(2).random(steps)

    def make():
        if kind == "ideal":
            return DelayChannel(profile, [0.0])
        return PacketChannel(profile, [0.0], spec, np.random.default_rng(0))

    needed = make().needed_steps(dt, delays, jitter_us)
    for k in (1, 7, 50, 123, 301):
        assert needed[k] == _first_use(make, k, delays, jitter_us, dt), k
    assert np.all(np.diff(needed) >= 0) and np.all(needed >= np.arange(steps))
    # from a later first step, given the delays far enough past the steps asked (100 steps,
    # beyond the 35 ms delay), the same answers: what a live side computes a chunk at a time
    first, asked, span = 150, 50, 150
    rows = slice(first, first + span)
    part = make().needed_steps(dt, delays[rows], jitter_us[rows], first)
    np.testing.assert_array_equal(part[:asked], needed[first : first + asked])
