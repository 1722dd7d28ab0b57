"""A live side's memory does not grow with the run's length: its tables are drawn a few chunks
ahead (and are the simulator's, chunk for chunk), its timing record is written a chunk at a
time, and the timing report is computed a part at a time from the file."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

from iiobs.live.options import LiveOptions
from iiobs.live.report import side_timing
from iiobs.live.side import LiveSide
from iiobs.live.sidelog import SideLog, timing_stem
from iiobs.live.tables import SideTables
from iiobs.logs.store import SUFFIX, StoredLog, read_log
from iiobs.scenario import paper_scenario, prepare_run, resolve
from iiobs.teleop.engine import CHUNK, EngineRun
from lockstep import lockstep


def _setup(realism: str | None = None, delay: float | None = None):
    scenario = paper_scenario()
    if delay is not None:
        constant = {"kind": "constant", "delay": delay}
        scenario = scenario.updated({"delay.master": constant, "delay.slave": constant})
    if realism is not None:
        scenario = scenario.with_realism(realism)
    return resolve(scenario)


def _prepared(setup, duration: float):
    with warnings.catch_warnings():  # (a 2.5 s delay breaks Eq. 14 for these gains)
        warnings.simplefilter("ignore", UserWarning)
        return prepare_run(setup, "observer", duration)


def _whole_run_tables(prepared, s: int):
    """Every chunk's tables drawn before the start, and the incoming channel's draws and
    arrival steps over the whole run at once (what a side did before it drew ahead)."""
    run = EngineRun(prepared)
    run.run_side(s)
    run.begin()
    steps = prepared.plan.steps + 1
    chunks = [{k: v.copy() for k, v in run.row_buffers().items()}]
    for k0 in range(CHUNK, steps, CHUNK):
        run.fill(k0, min(k0 + CHUNK, steps))
        chunks.append({k: v.copy() for k, v in run.row_buffers().items()})
    key = f"channel_{('master', 'slave')[1 - s]}."

    def whole(name: str) -> np.ndarray:
        if key + name not in chunks[0]:
            return np.zeros(steps)
        return np.concatenate([c[key + name][:CHUNK] for c in chunks])[:steps]

    delay, loss, jitter = whole("delay"), whole("loss_u"), whole("jitter_u")
    needed = run.channels[1 - s].needed_steps(prepared.plan.control_dt, delay, jitter)
    return chunks, delay, loss, jitter, needed


@pytest.mark.parametrize("realism, delay", [(None, None), ("typical", None), (None, 2.5)], ids=str)
def test_the_tables_drawn_ahead_are_the_whole_runs_drawn_before(realism, delay):
    """Chunk for chunk, the engine's tables and the incoming channel's delays, draws and
    arrival steps are those drawn for the whole run before its start: the paper's ideal
    channels, packet channels with losses and jitter, and a 2.5 s delay (longer than a
    chunk: the ideal channel's arrival rule reads two chunks ahead). Chunks more than
    ``behind`` back (two at 1 kHz: 4 s) are forgotten."""
    prepared = _prepared(_setup(realism, delay), 9.0)  # 4.5 chunks
    for s in (0, 1):
        chunks, delay_in, loss_in, jitter_in, needed = _whole_run_tables(prepared, s)
        run = EngineRun(prepared)
        run.run_side(s)
        run.begin()
        tables = SideTables(prepared, run, s)
        behind = tables.behind
        assert behind == 2
        try:
            for c in range(len(chunks)):
                tables.enter(c)
                for name, view in run.row_buffers().items():
                    np.testing.assert_array_equal(view, chunks[c][name], err_msg=f"{c} {name}")
                kept = range(max(c - behind, 0) * CHUNK, min((c + 2) * CHUNK, needed.size))
                for seq in kept:
                    assert tables.draws(seq) == (delay_in[seq], loss_in[seq], jitter_in[seq])
                    assert tables.needed(seq) == needed[seq], (c, seq)
                if c > behind:
                    assert tables.draws((c - behind) * CHUNK - 1) is None
                assert len(tables.incoming) <= behind + 2 + tables.ahead
        finally:
            tables.close()
        assert not tables._thread.is_alive()


def test_two_sides_stepped_past_several_chunks_are_the_simulated_run():
    """The live sides in lock step over 4.5 chunks with sensor noise, losses, bursts and
    jitter: every series of the merged run is the simulated run's, to the bit."""
    _, _, merged, simulated = lockstep(_setup("typical"), "observer", 9.0)
    assert merged.metrics["sync_error_max"] == simulated.metrics["sync_error_max"]


def test_a_sides_memory_does_not_grow_with_its_duration():
    """A side of a 400 s run holds what a side of a 4 s run holds (within 2 MB): before this
    side drew ahead, 400 s of tables alone were 64 MB."""

    def held(duration: float) -> int:
        prepared = _prepared(_setup(), duration)
        tracemalloc.start()
        try:
            side = LiveSide(prepared, LiveOptions("master"))
            side.close()
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    short, long = held(4.0), held(400.0)
    assert long - short < 2 << 20, (short, long)


def test_the_timing_record_is_streamed_and_its_report_read_a_part_at_a_time(tmp_path):
    """Twelve chunks of step times and the peer's packets (some lost, some late, one heard
    after the fault): at most four chunks in memory, the file the record, the counts
    those of the whole arrays and the report the one numpy gives on them, whole."""
    dt, steps = 1e-3, 12 * CHUNK - 700
    rng = np.random.default_rng(4)
    late = rng.exponential(30e3, steps + 1)
    compute = rng.exponential(200e3, steps + 1)
    heard = rng.random(steps + 1) > 0.05
    latency = np.where(heard, rng.normal(80e3, 20e3, steps + 1), np.nan)
    lag = rng.integers(-20, 3, steps + 1)
    fault = steps - 1500
    log = SideLog("master", steps, dt, tmp_path, behind=2)
    for k in range(steps + 1):
        if k % CHUNK == 0:
            log.enter(k // CHUNK)
            assert len(log.chunks) <= 4
        log.step(k, late[k], compute[k])
        if heard[k]:
            assert log.kept(k) and not log.heard(k)
            log.packet(k, latency[k], k + 2, k + 2 - lag[k])
            assert log.heard(k)
        if k == fault:
            log.fault(k)
    assert not log.kept(0)
    log.finish(steps + 1)
    assert log.counts(fault) == {
        "received": int(heard.sum()),
        "lost": int(fault - heard[:fault].sum()),
        "late": int(np.count_nonzero(lag[heard] > 0)),
    }
    stored = StoredLog(tmp_path / f"{timing_stem('master')}{SUFFIX}")
    record = read_log(stored.path)
    assert len(stored.files) == 12 and record["t"].size == steps + 1
    np.testing.assert_array_equal(record["late_ns"], late)
    np.testing.assert_array_equal(record["packet_latency_ns"], latency)
    np.testing.assert_array_equal(
        record["packet_arrived_step"], np.where(heard, np.arange(steps + 1) + 2, -1)
    )
    timing = {
        "role": "master",
        "pacing": "hybrid",
        "steps_run": steps + 1,
        "fault": None,
        "safe_state": None,
        "control_rate_hz": 1 / dt,
        "packets": log.counts(steps + 1),
        "drops": {},
        "clock": {},
    }
    report = side_timing(timing, stored.chunks())
    assert report == side_timing(timing, [record])
    x = latency[heard] * 1e-3
    assert report["one_way_latency_us"]["p99"] == np.percentile(x, 99)
    assert report["one_way_latency_us"]["n"] == heard.sum()
    assert report["step_us"]["max"] == compute.max() * 1e-3
    assert report["packets"]["late_steps_max"] == lag[heard].max()
    misses = np.count_nonzero(late + compute > 1e6)
    assert report["deadline_misses"] == misses > 0
    starts = np.arange(steps + 1) * 1e6 + late
    assert report["achieved_rate_hz"] == steps / ((starts[-1] - starts[0]) * 1e-9)


def test_packets_lost_are_counted_over_the_steps_run_and_early_ones_stay_early(tmp_path):
    """A side that ran 3000 of 5000 steps, its peer heard up to its step 3100 (ahead of it,
    and in the linger after its loop): lost counts the steps it ran only; every packet ahead
    of the simulator's arrival step, the most steps late is negative."""
    log = SideLog("slave", 5000, 1e-3, tmp_path, behind=2)
    heard = np.ones(3101, bool)
    heard[[5, 2500, 2999, 3050]] = False
    for k in range(3000):
        if k % CHUNK == 0:
            log.enter(k // CHUNK)
        log.step(k, 1e3, 2e3)
    for seq in np.flatnonzero(heard):
        log.packet(int(seq), 5e4, int(seq), int(seq) + 20)  # 20 steps early
    assert log.counts(3000) == {"received": int(heard.sum()), "lost": 3, "late": 0}
    log.finish(3000)
    timing = {
        "role": "slave",
        "pacing": "hybrid",
        "steps_run": 3000,
        "fault": None,
        "safe_state": None,
        "control_rate_hz": 1000.0,
        "packets": log.counts(3000),
        "drops": {},
        "clock": {},
    }
    stored = StoredLog(tmp_path / f"{timing_stem('slave')}{SUFFIX}")
    assert stored.rows == 3101  # the steps run, and the peer's heard after them
    assert side_timing(timing, stored.chunks())["packets"]["late_steps_max"] == -20
