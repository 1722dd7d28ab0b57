"""Live teleoperation: the datagram format, the clock offset, the socket's filtering, and
short live runs on loopback (two processes): completion, equality with the simulation when the
network is faster than the scenario's delay, a killed peer, garbage on the ports."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from iiobs.cli import main
from iiobs.errors import ConfigError
from iiobs.live import Kind, PacketError, StateWriter, decode, encode, offset_from
from iiobs.live.auth import SessionKeys
from iiobs.live.clock import Pacer
from iiobs.live.link import Link
from iiobs.live.packet import HEADER, MAGIC, OPERATOR_ROLE, SLAVE, StateLayout
from iiobs.live.session import free_ports
from iiobs.logs.store import read_log
from iiobs.scenario import SCENARIO_DIR
from live_sides import RELAXED, running, serve
from lockstep import lockstep

KEYS = SessionKeys(bytes(range(32)))


@pytest.mark.parametrize("keys", [None, KEYS])
def test_every_kind_round_trips(keys):
    rng = np.random.default_rng(0)
    session = 0xDEADBEEF12345678
    key = None if keys is None else keys.of(session)
    for kind in Kind:
        payload = rng.normal(size=int(kind) % 4)
        data = encode(kind, SLAVE, session, 4321, -5, payload, flags=1, counter=9, key=key)
        assert len(data) == HEADER.size + 8 * payload.size + (0 if key is None else 16)
        p = decode(data, session, keys)
        assert (p.kind, p.role, p.session, p.seq, p.sent_ns, p.flags, p.counter) == (
            kind,
            SLAVE,
            session,
            4321,
            -5,
            1,
            9,
        )
        np.testing.assert_array_equal(p.payload, payload)


def test_the_mac_is_the_documented_hmac():
    """The spec's MAC, computed here from hashlib alone: HMAC-SHA256 under the session key
    HMAC-SHA256(key, "iiobs live session" || session as u64 LE), over header and payload,
    its first 16 bytes; the session key derivation against RFC 4231's test case 2."""
    import hashlib

    def hmac_sha256(key: bytes, data: bytes) -> bytes:  # RFC 2104, by hand
        key = key.ljust(64, b"\0")
        inner = hashlib.sha256(bytes(b ^ 0x36 for b in key) + data).digest()
        return hashlib.sha256(bytes(b ^ 0x5C for b in key) + inner).digest()

    assert hmac_sha256(b"Jefe", b"what do ya want for nothing?").hex() == (
        "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
    )
    key = bytes(range(32))
    session_key = hmac_sha256(key, b"iiobs live session" + (77).to_bytes(8, "little"))
    data = encode(Kind.STATE, SLAVE, 77, 3, 11, [0.5, 0.25], counter=4, key=KEYS.of(77))
    assert data[-16:] == hmac_sha256(session_key, data[:-16])[:16]
    assert data[10:12] == (16).to_bytes(2, "little")  # the MAC's length, in the header


def test_the_state_writer_rewrites_one_datagram():
    writer = StateWriter(SLAVE, 99, StateLayout(7), KEYS.of(99))
    y = np.linspace(-1, 1, 7)
    first = bytes(writer.write(10, 1, 123, y=y))
    second = decode(bytes(writer.write(11, 2, 456, y=2 * y)), 99, KEYS)
    assert len(first) == 44 + 7 * 8 + 16 == 116  # the documented size of a 7-DOF STATE
    assert decode(first, 99, KEYS).seq == 10
    assert (second.seq, second.counter, second.sent_ns) == (11, 2, 456)
    np.testing.assert_array_equal(second.payload, 2 * y)
    plain = StateWriter(SLAVE, 99, StateLayout(7), None)
    assert len(plain.write(1, 1, 0, y=y)) == 100


def _state(session=1, key=None) -> bytes:
    return encode(Kind.STATE, 0, session, 0, 0, [1.0], key=key)


def _resession(data: bytes, session: int) -> bytes:
    """``data`` with another session in its header (its MAC left as it was)."""
    return data[:12] + session.to_bytes(8, "little") + data[20:]


@pytest.mark.parametrize(
    "data, keys, reason",
    [
        (b"IIOB", None, "malformed"),
        (b"XXXX" + bytes(40), None, "malformed"),
        (_state()[:-1], None, "malformed"),
        (MAGIC + bytes([1]) + _state()[5:], None, "version"),
        (_state(session=2), None, "foreign"),
        (_state()[:5] + bytes([200]) + _state()[6:], None, "malformed"),
        (_state(), KEYS, "unauthenticated"),
        (_state(key=KEYS.of(1)), None, "unverifiable"),
        (_state(key=SessionKeys(bytes(32)).of(1)), KEYS, "forged"),
        (_resession(_state(2, KEYS.of(2)), 1), KEYS, "forged"),
        (_state(key=KEYS.of(1))[:-1] + b"x", KEYS, "forged"),
    ],
)
def test_what_is_not_ours_is_refused_with_its_reason(data, keys, reason):
    with pytest.raises(PacketError) as info:
        decode(data, session=1, keys=keys)
    assert info.value.reason == reason


def test_the_offset_comes_from_the_shortest_round_trip():
    rng = np.random.default_rng(1)
    true_offset = 123_456_789  # master minus slave, ns
    exchanges = []
    for _ in range(32):
        t1 = int(rng.integers(0, 10**9))
        up, down, turn = (int(x) for x in rng.integers(5_000, 400_000, 3))
        t2 = t1 + up + true_offset
        t3 = t2 + turn
        t4 = t3 - true_offset + down
        exchanges.append((t1, t2, t3, t4))
    est = offset_from(exchanges)
    best = min(exchanges, key=lambda e: (e[3] - e[0]) - (e[2] - e[1]))
    assert est.round_trip_ns == (best[3] - best[0]) - (best[2] - best[1])
    assert abs(est.offset_ns - true_offset) <= est.round_trip_ns / 2
    with pytest.raises(ConfigError):
        offset_from([])


def test_a_pacer_waits_for_absolute_deadlines():
    pacer = Pacer(time.monotonic_ns(), 2_000_000, "hybrid")
    for k in (1, 2, 5):
        assert pacer.wait(k) >= pacer.deadline(k)
    with pytest.raises(ConfigError, match="pacing"):
        Pacer(0, 1, "yield")


def test_the_link_takes_only_its_peer_and_session():
    a_port, b_port, c_port = free_ports(3)
    link = Link(("127.0.0.1", a_port), ("127.0.0.1", b_port), 5, "test")
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", b_port))
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", c_port))
    good = encode(Kind.STATE, SLAVE, 5, 3, 0, [0.5, 0.25])
    try:
        for data in (b"", b"garbage", good[:20], encode(Kind.STATE, SLAVE, 6, 3, 0, [0.5]), good):
            peer.sendto(data, ("127.0.0.1", a_port))
        stranger.sendto(good, ("127.0.0.1", a_port))
        time.sleep(0.05)
        got = list(link.receive(timeout=0.5))
    finally:
        peer.close(), stranger.close(), link.close()
    assert [p.seq for p, _ in got] == [3]
    drops = link.drop_counts()
    assert (drops["malformed"], drops["foreign"], drops["sender"]) == (3, 1, 1)
    with pytest.raises(ConfigError, match="cannot bind"):
        taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        taken.bind(("127.0.0.1", 0))
        try:
            Link(taken.getsockname(), None, 1, "the master")
        finally:
            taken.close()


def _constant_delay_scenario(tmp_path: Path, delay: float) -> Path:
    text = (SCENARIO_DIR / "paper.toml").read_text()
    head = text[: text.index("[delay.master]")]
    tail = text[text.index("# F_hy") :]
    path = tmp_path / "constant.toml"
    path.write_text(
        head
        + f'[delay.master]\nkind = "constant"\ndelay = {delay}\n\n'
        + f'[delay.slave]\nkind = "constant"\ndelay = {delay}\n\n'
        + tail
    )
    return path


def test_a_live_run_completes_with_both_logs_and_its_report(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["live", "--duration", "2", "--feedback", "observer", *RELAXED]
    stored = ["--log-rate", "500", "--format", "parquet", "csv", "npz"]  # as iiobs run's
    assert main([*args, *stored, "--out", str(out)]) == 0
    timing = json.loads((out / "timing.json").read_text())
    report = timing["runs"]["observer"]
    assert timing["session_peak_rss_mb"] > 0
    for role in ("master", "slave"):
        side = report["sides"][role]
        assert side["peak_rss_mb"] > 0  # each process's own
        assert side["steps_run"] == 2001 and side["fault"] is None
        assert side["packets"]["received"] == 2001 and side["packets"]["lost"] == 0
        assert side["one_way_latency_us"]["n"] == 2001
        assert (out / "live" / "observer" / f"{role}.timing.parquet").is_dir()
        assert (out / "live" / "observer" / f"{role}.parquet").is_dir()
    metrics = json.loads((out / "metrics.json").read_text())["observer"]
    assert metrics["stable"] and metrics["simulated_s"] == pytest.approx(2.0)
    log = read_log(out / "observer.parquet")
    for name in ("q_master", "q_slave", "xh_master", "xh_slave", "delay_master", "V1"):
        assert np.all(np.isfinite(log[name])), name
    # every second row stored, in each format asked for; each side's own log keeps every row
    assert log["t"].size == 1001 and np.allclose(np.diff(log["t"]), 2e-3)
    assert (out / "observer.csv").read_text().count("\n") == 1 + 1001
    assert np.load(out / "observer.npz")["t"].size == 1001
    assert read_log(out / "live" / "observer" / "master.parquet", ["t"])["t"].size == 2001
    # the paper's delays reach 0, where the simulation's zero latency cannot be matched; the
    # trajectories still agree to a fraction of the synchronisation error
    cmp = report["versus_simulated"]
    assert cmp["q_rms_difference_rad"] < 1e-3 * cmp["sync_error_max"]["simulated"] * 100
    assert "deadline misses" in (out / "timing.md").read_text()
    # sides that ended a step apart (a fault, Ctrl-C) merge over the steps both logged
    from iiobs.live.session import SideFiles, merge
    from iiobs.scenario import paper_scenario, prepare_run, resolve

    folder = out / "live" / "observer"
    master, slave = (SideFiles.read(folder, role) for role in ("master", "slave"))
    assert master is not None and slave is not None
    slave.log = {k: v[:-1] for k, v in slave.log.read().items()}
    merged = merge(prepare_run(resolve(paper_scenario()), "observer", 2.0), master, slave, 1.0)
    assert merged.t.size == 2000 and np.all(np.isfinite(merged["V1"]))


def test_a_live_view_shows_both_arms_while_it_runs(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["live", "--duration", "1.5", "--feedback", "state", "--view", "--no-compare", *RELAXED]
    assert main([*args, "--out", str(out)]) == 0
    view = json.loads((out / "timing.json").read_text())["view"]
    assert view["url"].startswith("http://127.0.0.1:") and view["frames"] >= 10
    assert "live view: http://127.0.0.1:" in capsys.readouterr().err


@pytest.mark.parametrize("realism", [None, "typical"])
def test_two_live_sides_fed_in_time_are_the_simulated_run(tmp_path, realism):
    """The live sides without the network: each steps its own arm and takes the other's
    readings as a network faster than the scenario's 20 ms delay brings them; merged, they
    are the simulated run, every column to the bit (ideal channels, and the packet channels'
    losses, bursts and jitter with sensor noise: every random number is the simulator's)."""
    from iiobs.scenario import load_scenario, resolve

    scenario = load_scenario(_constant_delay_scenario(tmp_path, 0.02))
    setup = resolve(scenario.with_realism(realism) if realism else scenario)
    _, _, merged, simulated = lockstep(setup, "observer", 1.5)
    assert merged.metrics["sync_error_max"] == simulated.metrics["sync_error_max"]


def test_the_sides_logs_merged_a_part_at_a_time_are_the_run_merged_whole(tmp_path):
    """The sides' logs stored in parts of 250 and 333 rows and merged 128 rows at a time into
    a log of parts of 700 rows: the run merged whole in memory, every series to the bit, the
    same metrics (the metrics computed as the merge goes)."""
    from iiobs.live.session import SideFiles, merge
    from iiobs.logs.store import RunLog, StoredLog
    from iiobs.scenario import load_scenario, prepare_run, resolve
    from iiobs.teleop.engine import layout_of

    setup = resolve(load_scenario(_constant_delay_scenario(tmp_path, 0.02)))
    _, logs, whole, _ = lockstep(setup, "observer", 1.5)
    prepared = prepare_run(setup, "observer", 1.5)
    layout = layout_of(prepared.tele)
    stored = []
    for role, side, rows in zip(("master", "slave"), logs, (250, 333)):
        log = RunLog(tmp_path / "sides", role, layout.series, part_rows=rows)
        log.append(side.log["t"], layout.join(side.log, side.rows))
        log.close()
        stored.append(SideFiles(StoredLog(log.path), side.doc))
    sink = RunLog(tmp_path / "merged", "observer", layout.series, part_rows=700)
    parts = merge(prepared, stored[0], stored[1], 1.0, sink, part_rows=128)
    assert whole.t.size == 1501 and len(StoredLog(sink.path).files) == 3
    np.testing.assert_array_equal(parts.t, whole.t)
    assert list(parts.series) == list(whole.series)
    for key, values in whole.series.items():
        np.testing.assert_array_equal(parts[key], values, err_msg=key)
    assert json.dumps(parts.metrics) == json.dumps(whole.metrics)


def test_a_killed_slave_stops_the_master_safely_with_its_log(tmp_path):
    # (0.2 s rather than the default 20 ms: a busy test runner must not trip it before the
    # kill; the staleness rule, which a killed peer trips too, left out of the way)
    ports = free_ports(2)
    master = serve(
        "master",
        ports,
        tmp_path,
        "--duration",
        "20",
        "--timeout",
        "0.2",
        "--stale",
        "1",
        "--safe-duration",
        "0.5",
    )
    # the slave's own timeout long: on a loaded machine it runs on past its first chunk
    slave = serve("slave", ports, tmp_path / "s", "--duration", "20", *RELAXED, "--timeout", "5")
    try:
        running(master)
        running(slave)
        # (any time: the slave is killed while both run; past its first chunk of 2 s)
        parts = tmp_path / "s" / "slave.parquet"
        while len(list(parts.glob("part-*"))) < 1:
            time.sleep(0.05)
        slave.kill()
        _, err = master.communicate(timeout=60)
    finally:
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert master.returncode == 3
    lines = err.strip().splitlines()
    assert lines[-1].startswith("iiobs: the slave was silent for 201 steps (0.201 s)"), lines[-1]
    # the killed slave's log: every chunk it finished, each whole
    kept = read_log(parts, ["q_slave"])
    assert kept["t"].size % 2000 == 0 and kept["t"].size >= 2000
    assert np.all(np.isfinite(kept["q_slave"])) and not (tmp_path / "s" / "slave.json").exists()
    doc = json.loads((tmp_path / "master.json").read_text())["timing"]
    assert doc["safe_state"] == "hold"
    fault = doc["fault_step"]
    # each transition logged with its time and cause, and said as it happened
    hold, stopped = doc["transitions"]
    assert (hold["step"], hold["state"], stopped["state"]) == (fault, "hold", "stopped")
    assert hold["cause"].startswith("the slave was silent") and hold["utc"].endswith("Z")
    assert stopped["step"] == fault + 500
    assert any(
        line.startswith("iiobs serve: master at t = ") and ": hold: " in line for line in lines
    )
    log = {**read_log(tmp_path / "master.timing.parquet"), **read_log(tmp_path / "master.parquet")}
    t, q = log["t"], log["q_master"]
    last = int(log["packet_arrived_step"].max())  # the step that took the last datagram
    # silence is counted in the master's own steps: the fault is the first step more than
    # 200 steps (the timeout) after the one that took the last datagram
    assert fault == last + 201
    assert t.size == fault + 501  # the safe state's 0.5 s logged after the fault
    assert np.all(np.isfinite(q))
    # held where it was, against the human's push (at most 5 N on P = 100 N m/rad)
    assert np.abs(q[fault:] - q[fault]).max() < 0.1


def test_garbage_and_strangers_are_counted_and_ignored(tmp_path):
    ports = free_ports(2)
    procs = [
        serve(role, ports, tmp_path / role, "--duration", "1.5", *RELAXED)
        for role in ("master", "slave")
    ]
    stop = threading.Event()

    def spray() -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = np.random.default_rng(3)
        while not stop.is_set():
            for port in ports:
                s.sendto(rng.bytes(int(rng.integers(0, 200))), ("127.0.0.1", port))
                s.sendto(encode(Kind.STATE, SLAVE, 77, 5, 0, [9.0, 9.0]), ("127.0.0.1", port))
            time.sleep(0.002)
        s.close()

    try:
        for p in procs:
            running(p)
        thread = threading.Thread(target=spray)
        thread.start()
        codes = [p.wait(timeout=60) for p in procs]
    finally:
        stop.set()
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert codes == [0, 0]
    for role in ("master", "slave"):
        timing = json.loads((tmp_path / role / f"{role}.json").read_text())["timing"]
        assert timing["drops"]["sender"] > 100
        assert timing["packets"]["received"] == 1501


def test_a_slave_of_another_scenario_is_refused_on_both_sides(tmp_path):
    ports = free_ports(2)
    master = serve("master", ports, tmp_path, "--duration", "2", "--start-timeout", "20")
    slave = serve("slave", ports, tmp_path / "s", "--duration", "3")
    try:
        _, master_err = master.communicate(timeout=60)
        _, slave_err = slave.communicate(timeout=60)
    finally:
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert (master.returncode, slave.returncode) == (2, 2)
    for err, who in ((master_err, "slave"), (slave_err, "master")):
        line = err.strip().splitlines()[-1]
        assert line.startswith(f"iiobs: error: the {who} at 127.0.0.1:"), line
        assert "2 joints at 1000 Hz for 3000 steps" in line
        assert "2 joints at 1000 Hz for 2000 steps" in line


def test_an_external_operator_drives_the_master(tmp_path):
    ports = free_ports(3)
    procs = [
        # (a pushing thread of a busy test runner may pause longer than the default 20 ms)
        serve(
            "master",
            ports,
            tmp_path,
            "--duration",
            "1.0",
            "--operator-port",
            str(ports[2]),
            *RELAXED,
        ),
        serve("slave", ports, tmp_path / "s", "--duration", "1.0", *RELAXED),
    ]
    stop = threading.Event()

    def push() -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        counter = 0
        while not stop.is_set():
            counter += 1
            force = [0.0, 3.0, 0.0]
            s.sendto(
                encode(Kind.OPERATOR, OPERATOR_ROLE, 0, 0, time.monotonic_ns(), force, 0, counter),
                ("127.0.0.1", ports[2]),
            )
            s.sendto(b"junk", ("127.0.0.1", ports[2]))
            time.sleep(0.001)
        s.close()

    thread = threading.Thread(target=push)
    thread.start()
    try:
        codes = [p.wait(timeout=60) for p in procs]
    finally:
        stop.set()
        thread.join()
    assert codes == [0, 0]
    force = read_log(tmp_path / "master.parquet")["force_human"]
    assert np.allclose(force[-200:], [0.0, 3.0, 0.0])  # not the scenario's 1 + 4 sin(...)
    timing = json.loads((tmp_path / "master.json").read_text())["timing"]
    assert timing["operator"]["packets"] > 100
    assert timing["operator"]["drops"]["malformed"] > 100


def test_ctrl_c_stops_both_sides_and_keeps_what_they_logged(tmp_path):
    out = tmp_path / "out"
    live = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "iiobs.cli",
            "live",
            "--duration",
            "30",
            "--feedback",
            "observer",
            "--no-compare",
            *RELAXED,
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # a test runner may start children with SIGINT ignored; a terminal's Ctrl-C is not
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert live.stderr is not None
        running = set()
        while running != {"master", "slave"}:  # live says when each side's loop runs
            line = live.stderr.readline()
            assert line, "live ended before both sides ran"
            for role in ("master", "slave"):
                if line.startswith(f"live [observer]: {role} running"):
                    running.add(role)
        os.killpg(live.pid, signal.SIGINT)
        _, err = live.communicate(timeout=120)
    finally:
        if live.poll() is None:
            live.kill()
    assert live.returncode == 130, err
    assert "interrupted at t = " in err.strip().splitlines()[-1]
    log = read_log(out / "observer.parquet")
    assert 0 < log["t"][-1] < 30 and np.all(np.isfinite(log["q_slave"]))
    report = json.loads((out / "timing.json").read_text())["runs"]["observer"]
    assert report["exit_codes"] == {"master": 130, "slave": 130}


def test_the_relay_holds_loses_and_stands_in_for_the_peer():
    from iiobs.live.relay import NetworkSpec, Relay

    master_port, slave_port = free_ports(2)
    master = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    master.bind(("127.0.0.1", master_port))
    slave = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    slave.bind(("127.0.0.1", slave_port))
    slave.settimeout(1.0)
    spec = NetworkSpec(delay=0.02, jitter=0.005, loss=0.3, seed=4)
    relay = Relay(spec, ("127.0.0.1", master_port), ("127.0.0.1", slave_port))
    try:
        sent = {}
        for i in range(100):
            sent[i] = time.monotonic()
            master.sendto(i.to_bytes(4, "little"), ("127.0.0.1", relay.ports[1]))
        got = []
        while True:
            try:
                data, sender = slave.recvfrom(64)
            except TimeoutError:
                break
            i = int.from_bytes(data, "little")
            got.append(i)
            assert sender == ("127.0.0.1", relay.ports[0])  # as if from the master's stand-in
            assert time.monotonic() - sent[i] >= 0.02
    finally:
        stats = relay.close()
        master.close(), slave.close()
    assert stats["lost"] + len(got) == 100 and 15 <= stats["lost"] <= 45
    assert got != sorted(got)  # 5 ms of jitter reorders datagrams sent 0.1 ms apart
    with pytest.raises(ConfigError, match="loss"):
        NetworkSpec.parse("5,1,1.5")


def test_a_live_run_through_an_emulated_network(tmp_path):
    out = tmp_path / "out"
    args = ["live", "--duration", "1.5", "--feedback", "observer", "--network", "3,1", *RELAXED]
    assert main([*args, "--out", str(out)]) == 0
    entry = json.loads((out / "timing.json").read_text())["runs"]["observer"]
    assert entry["network"]["forwarded"] > 2900
    for side in entry["sides"].values():
        assert side["one_way_latency_us"]["p50"] >= 3000  # the relay's hold, measured
        assert side["packets"]["late"] > 0  # the paper's delay drops below 3 ms


def test_bad_live_options_are_one_line(capsys, tmp_path):
    side = tmp_path / "master.side.json"
    side.write_text("{}")
    assert main(["serve", "--side", str(side)]) == 2
    assert "not a side-settings file of this version" in capsys.readouterr().err
    assert main(["serve", "master", "--side", str(side), "--timeout", "1"]) == 2
    assert "give no role, timeout with it (only --out)" in capsys.readouterr().err
    assert main(["serve"]) == 2
    assert "serve needs a role (master or slave), or --side FILE" in capsys.readouterr().err
    from iiobs.live.options import LiveOptions
    from iiobs.live.settings import SideSettings
    from iiobs.scenario import paper_scenario, scenario_data

    good = SideSettings(
        scenario_data(paper_scenario()), "paper", "state", 2.0, LiveOptions("slave")
    )
    assert SideSettings.read(good.write(side)) == good
    broken = side.read_text().replace('"duration": 2.0', '"duration": "soon"')
    side.write_text(broken)
    assert main(["serve", "--side", str(side)]) == 2
    assert "duration must be a number of seconds > 0" in capsys.readouterr().err
    assert main(["serve", "master", "--timeout", "0", "--out", "/tmp/unused-live"]) == 2
    assert "timeout must be > 0" in capsys.readouterr().err
    assert main(["serve", "slave", "--operator-port", "5000"]) == 2
    assert "operator" in capsys.readouterr().err
    assert main(["serve", "master", "--master-port", "70000"]) == 2
    assert "master port 70000 is not in 1..65535" in capsys.readouterr().err
