"""Runs of any length: the log streamed to disk in parts as the run goes (iiobs.logs.store),
the metrics computed as it goes, both the same as the run kept in memory; a run cut by Ctrl-C
or a full disk leaves a log readable up to its last part."""

from __future__ import annotations

import errno
import json
import math
import signal
import subprocess
import sys
import time
from fractions import Fraction

import numpy as np
import pytest

import iiobs
from iiobs.cli import main
from iiobs.logs.store import DiskFull, LogWriter, RunLog, StoredLog, read_log
from iiobs.native.layout import LogLayout
from iiobs.outputs.folder import LogRates, run_log
from iiobs.scenario import arm_scenario, paper_scenario, prepare_run, resolve
from iiobs.teleop import engine, run_batch
from iiobs.teleop.engine import layout_of
from iiobs.teleop.exact import ExactSquares, ExactSum
from iiobs.teleop.metrics import run_metrics

SERIES = (("a", 1, False), ("q", 3, True), ("one", 1, True))


def _table(rng, rows):
    return rng.normal(size=(rows, 5)) * 10.0 ** rng.integers(-12, 6, size=(rows, 5))


def test_a_log_written_in_small_parts_reads_back_as_written(tmp_path):
    rng = np.random.default_rng(1)
    t, table = np.arange(1000) * 1e-3, _table(rng, 1000)
    writer = LogWriter(tmp_path / "x.parquet", SERIES, part_rows=37)
    at = 0
    for size in rng.integers(0, 90, size=40).tolist() + [1000]:
        writer.append(t[at : at + size], table[at : at + size])
        at = min(at + size, 1000)
    writer.close()
    log = StoredLog(tmp_path / "x.parquet")
    assert log.rows == 1000 and len(log.files) == math.ceil(1000 / 37)
    back = log.read()
    assert np.array_equal(back["t"], t) and np.array_equal(back["a"], table[:, 0])
    assert np.array_equal(back["q"], table[:, 1:4]) and back["one"].shape == (1000, 1)
    for every in (3, 7, 1000):
        assert np.array_equal(log.read(["q"], every=every)["q"], table[::every, 1:4])
    assert log.read(max_rows=100)["t"].size <= 100
    decimated = LogWriter(tmp_path / "y.parquet", SERIES, every=4, part_rows=10)
    for start in range(0, 1000, 33):
        decimated.append(t[start : start + 33], table[start : start + 33])
    decimated.close()
    assert np.array_equal(read_log(tmp_path / "y.parquet")["t"], t[::4])
    with pytest.raises(iiobs.IiobsError, match="no 'b' series"):
        log.read(["b"])


def test_exact_squares_are_the_exact_sum_however_the_values_come():
    rng = np.random.default_rng(2)
    x = rng.normal(size=3000) * 10.0 ** rng.integers(-160, 150, size=3000)
    exact = sum(Fraction(float(v)) ** 2 for v in x.tolist())
    whole = ExactSquares()
    whole.add(x)
    split = ExactSquares()
    for part in np.array_split(x, [5, 6, 1000, 2999]):
        split.add(part)
    truth = math.sqrt(float(exact / x.size))
    assert whole.rms() == split.rms() == [truth]
    sums = ExactSum()
    for part in np.array_split(np.abs(x), [7, 2000]):
        sums.add(part)
    assert sums.mean() == [float(sum(Fraction(float(v)) for v in np.abs(x).tolist()) / x.size)]
    signed = ExactSum()  # values of both signs, cancelling over 300 orders of magnitude
    for part in np.array_split(np.concatenate([x, -x[::2]]), [3, 1500, 4000]):
        signed.add(part)
    kept = x.tolist() + (-x[::2]).tolist()
    assert signed.mean() == [float(sum(Fraction(float(v)) for v in kept) / len(kept))]
    with_nan = ExactSquares()
    with_nan.add(np.array([1.0, np.nan]))
    assert math.isnan(with_nan.rms()[0])


def test_the_percentile_past_memory_is_numpys_to_the_last_bit(monkeypatch):
    from iiobs.teleop import exact

    monkeypatch.setattr(exact, "READ", 1000)  # the selection reads the file in many pieces
    rng = np.random.default_rng(3)
    for trial in range(40):
        n = int(rng.integers(1, 20_000))
        x = [
            rng.exponential(size=n) * 10.0 ** rng.integers(-8, 3),
            np.round(rng.normal(size=n), 2),  # ties and negative values
            np.full(n, 0.1234),
            np.abs(rng.normal(size=n)) ** 7,
        ][trial % 4]
        spilled = exact.Percentile(in_memory=int(rng.integers(1, 500)))
        for part in np.split(x, np.sort(rng.integers(0, n, size=5))):
            spilled.add(part)
        assert spilled.file is not None or n <= spilled.in_memory
        for q in (99, 50, 0, 100, 37.3):
            assert spilled.percentile(q) == float(np.percentile(x, q)), (trial, q)
    with_nan = exact.Percentile(in_memory=2)
    with_nan.add(np.array([1.0, np.nan, 2.0, 3.0]))
    assert math.isnan(with_nan.percentile(99))
    with_nan.close()


def _without_timing(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in ("wall_s", "realtime_factor")}


@pytest.fixture(scope="module")
def paper():
    return resolve(paper_scenario())


@pytest.mark.parametrize("realism", [None, "typical"])
def test_a_streamed_run_is_the_run_in_memory(paper, realism, tmp_path):
    setup = paper if realism is None else resolve(paper_scenario().with_realism(realism))
    run = prepare_run(setup, "observer", 3.0)
    memory = run_batch([run], diverged="return")[0]
    layout = LogLayout(run.tele.nv, realism is not None)
    sink = RunLog(tmp_path, "observer", layout.series, csv_every=1, part_rows=333)
    streamed = run_batch([run], diverged="return", sinks=[sink])[0]
    assert np.array_equal(streamed.t, memory.t)
    for name, series in memory.series.items():
        assert np.array_equal(streamed.series[name], series), name
    assert _without_timing(streamed.metrics) == _without_timing(memory.metrics)
    assert _without_timing(run_metrics(memory)) == _without_timing(memory.metrics)
    # the CSV streamed is the one a result in memory saves
    memory.save(tmp_path / "saved", "observer")
    saved = (tmp_path / "saved" / "observer.csv").read_text()
    assert (tmp_path / "observer.csv").read_text() == saved


def test_a_task_coupled_run_streams_and_measures_as_the_run_in_memory(tmp_path, monkeypatch):
    """Unlike arms in task space (touch -> ur5, the device's actuators limited): its log
    streamed in small parts and its running metrics (in m, the transparency, the saturation
    shares) are the run in memory's, whatever the engine's chunk."""
    setup = resolve(arm_scenario("touch_ur5"))
    run = prepare_run(setup, "observer", 3.0)  # the contact at 1.24 s
    memory = run_batch([run], diverged="return")[0]
    monkeypatch.setattr(engine, "CHUNK", 97)
    sink = RunLog(tmp_path, "observer", layout_of(run.tele).series, part_rows=333)
    streamed = run_batch([run], diverged="return", sinks=[sink])[0]
    assert "ee_slave" in memory.series and "saturation_master" in memory.series
    for name, series in memory.series.items():
        assert np.array_equal(streamed.series[name], series), name
    expected = _without_timing(memory.metrics)
    assert _without_timing(streamed.metrics) == expected == _without_timing(run_metrics(memory))
    assert expected["sync_unit"] == "m" and expected["transparency_ratio"] is not None
    assert expected["saturation_share_master"] is not None


def test_metrics_do_not_depend_on_the_engine_chunk(paper, monkeypatch):
    run = prepare_run(paper, "observer", 6.0)  # a contact: impact and phases across chunks
    default = run_batch([run], diverged="return")[0]
    monkeypatch.setattr(engine, "CHUNK", 97)
    small = run_batch([run], diverged="return")[0]
    assert np.array_equal(small["xh_master"], default["xh_master"])
    assert _without_timing(small.metrics) == _without_timing(default.metrics)
    assert default.metrics["contact_time"] is not None


def test_a_full_disk_keeps_the_parts_written_and_says_so_in_one_line(
    paper, tmp_path, monkeypatch, capsys
):
    import pyarrow.parquet as pq

    write = pq.write_table
    calls, room = [], [2]

    def fills_up(table, where, **options):
        calls.append(where)
        if len(calls) > room[0]:
            with open(where, "wb") as fh:  # a part begun, then no space
                fh.write(b"PAR1")
            raise OSError(errno.ENOSPC, "No space left on device")
        return write(table, where, **options)

    monkeypatch.setattr(pq, "write_table", fills_up)
    run = prepare_run(paper, "observer", 3.0)
    sink = run_log(tmp_path, "observer", run, LogRates())
    sink.sink.parquet.part_rows = 500
    with pytest.raises(DiskFull, match="disk is full; kept observer.parquet 1000 rows"):
        run_batch([run], diverged="return", sinks=[sink])
    log = StoredLog(tmp_path / "observer.parquet")
    assert log.rows == 1000 and not list(log.path.glob(".*"))
    np.testing.assert_allclose(log.read(["t"])["t"], np.arange(1000) * 1e-3)
    calls.clear()
    room[0] = 0
    args = ["run", "--duration", "1", "--feedback", "state", "--out", str(tmp_path / "cli")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the disk is full" in err[0], err


def test_log_rate_and_formats(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["run", "--duration", "1", "--feedback", "state", "--out", str(out)]
    assert main([*args, "--log-rate", "250", "--format", "npz", "csv"]) == 0
    log = read_log(out / "state.parquet")
    np.testing.assert_allclose(log["t"], np.arange(0, 1.0001, 4e-3), atol=1e-12)
    with np.load(out / "state.npz") as npz:
        assert np.array_equal(npz["q_master"], log["q_master"])
    assert len((out / "state.csv").read_text().splitlines()) == log["t"].size + 1
    metrics = json.loads((out / "metrics.json").read_text())["state"]
    assert metrics["simulated_s"] == pytest.approx(1.0)
    assert main([*args, "--log-rate", "300"]) == 2
    assert "1000/N Hz for a whole N" in capsys.readouterr().err


def test_ctrl_c_leaves_a_readable_log(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "iiobs.cli", "run", "--duration", "60", "--feedback", "observer"]
        + ["--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a test runner started in the background gives its children SIGINT ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not list(out.glob("observer.parquet/part-*")) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)  # the first part: 10 s of the run
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    log = read_log(out / "observer.parquet", ["q_master"])
    assert 9.99 <= log["t"][-1] < 60.0 and log["q_master"].shape == (log["t"].size, 2)
    np.testing.assert_allclose(np.diff(log["t"]), 1e-3)
    assert json.loads((out / "metrics.json").read_text())["observer"]["simulated_s"] >= 10.0
