"""Live sides as on two computers, and a second implementation of a side: master and slave in
two network namespaces joined by a veth pair, each binding its own address, with the key; and
examples/c_slave/slave.c (its own HMAC-SHA256, the documented datagrams, the paper's arm in
closed form) built and run in place of the slave against ``iiobs serve master``."""

from __future__ import annotations

import hmac
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iiobs.live.auth import write_key
from iiobs.live.hosts import ADDRESSES, TwoHosts, unavailable
from iiobs.live.session import SideFiles, free_ports, merge
from iiobs.logs.store import read_log
from live_sides import RELAXED, finish

EXAMPLE = Path(__file__).parents[1] / "examples" / "c_slave" / "slave.c"


def _serve(role: str, *args: str) -> list[str]:
    return [sys.executable, "-m", "iiobs.cli", "serve", role, "--start-timeout", "60", *args]


@pytest.mark.skipif(unavailable() is not None, reason=f"two hosts: {unavailable()}")
def test_master_and_slave_on_two_hosts_of_a_private_network(tmp_path):
    """Each side in its own namespace binding its own address (no loopback between them),
    authenticated; the slave learns the session from the master. The run is the loopback
    run's: every datagram received, the simulated trajectories within 1e-3 rad."""
    from iiobs.live.report import versus_simulated
    from iiobs.scenario import paper_scenario, prepare_run, resolve
    from iiobs.teleop import run_batch

    key = write_key(tmp_path / "lab.key")
    # (a busy test runner's processes pause for longer than the 20 ms watchdogs allow)
    common = ["--duration", "1.5", "--feedback", "observer", "--key", str(key), *RELAXED]
    master_args = _serve(
        "master", *common, "--bind", ADDRESSES[0], "--peer", ADDRESSES[1], "--out", str(tmp_path)
    )
    slave_args = _serve(
        "slave", *common, "--bind", ADDRESSES[1], "--peer", ADDRESSES[0], "--out", str(tmp_path)
    )
    with TwoHosts() as hosts:
        procs = [
            subprocess.Popen(
                hosts.command(i, args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
            )
            for i, args in enumerate((master_args, slave_args))
        ]
        (m_code, m_said), (s_code, s_said) = finish(*procs)
        names = hosts.names
    assert (m_code, s_code) == (0, 0), (m_said, s_said)
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not any(name in listed for name in names)  # removed on leaving
    files = {role: SideFiles.read(tmp_path, role) for role in ("master", "slave")}
    for f in files.values():
        assert f is not None
        timing = f.doc["timing"]
        assert timing["authenticated"] and timing["packets"]["received"] == 1501
        assert sum(timing["drops"].values()) == 0
        side = f.report()
        assert 0 < side["one_way_latency_us"]["p50"] < 5000
    assert files["master"].doc["options"]["bind"] == ADDRESSES[0]
    assert files["slave"].doc["options"]["session"] == 0  # it took the master's
    prepared = prepare_run(resolve(paper_scenario()), "observer", 1.5)
    live = merge(prepared, files["master"], files["slave"], 1.0)
    simulated = run_batch([prepare_run(resolve(paper_scenario()), "observer", 1.5)])[0]
    assert versus_simulated(live, simulated)["q_rms_difference_rad"] < 1e-3


def _build(tmp_path: Path) -> Path:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = tmp_path / "slave"
    built = subprocess.run(
        [cc, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(EXAMPLE), "-lm"],
        capture_output=True,
        text=True,
    )
    assert built.returncode == 0, built.stderr
    return exe


def test_a_c_program_takes_the_slave_s_place(tmp_path):
    """The C slave against iiobs's master: its HMAC-SHA256 is RFC 4231's; each side takes all
    of the other's datagrams (none refused: the MACs agree); the master positions the C side
    took are the master's own, bit for bit; its closed-form dynamics are Pinocchio's on the
    paper's URDF; and it follows the master (P+d)."""
    import pinocchio

    from iiobs import load_robot

    exe = _build(tmp_path)
    selftest = subprocess.run([str(exe), "--selftest"], capture_output=True, text=True)
    assert selftest.stdout.split() == [
        hmac.new(b"Jefe", b"what do ya want for nothing?", "sha256").hexdigest(),
        hmac.new(
            b"\xaa" * 131, b"Test Using Larger Than Block-Size Key - Hash Key First", "sha256"
        ).hexdigest(),
    ]
    key = write_key(tmp_path / "lab.key")
    ports = free_ports(2)
    net = ["--master-port", str(ports[0]), "--slave-port", str(ports[1])]
    master = subprocess.Popen(
        _serve(
            "master", "--duration", "2", "--feedback", "state", "--key", str(key), *net, *RELAXED
        )
        + ["--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    slave = subprocess.Popen(
        [str(exe), "--key", str(key), "--master", f"127.0.0.1:{ports[0]}", "--port", str(ports[1])]
        + ["--steps", "2000", "--timeout", "200", "--log", str(tmp_path / "c.csv")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    (m_code, m_said), (s_code, s_said) = finish(master, slave)
    assert (m_code, s_code) == (0, 0), (m_said, s_said)
    took, dropped = s_said.split("took ")[1].split("; dropped ")
    assert took == "2001 STATEs" and set(dropped.split()[1::2]) == {"0"}, s_said
    timing = json.loads((tmp_path / "master.json").read_text())["timing"]
    assert timing["packets"]["received"] == 2001 and sum(timing["drops"].values()) == 0
    c = np.genfromtxt(tmp_path / "c.csv", delimiter=",", names=True)
    assert c.size == 2001
    y_master = read_log(tmp_path / "master.parquet", ["y_master"])["y_master"]
    took = c["newest"] >= 0
    seqs = c["newest"][took].astype(int)
    np.testing.assert_array_equal(np.c_[c["qm1"], c["qm2"]][took], y_master[seqs])
    # its dynamics (no contact within 2 s) against Pinocchio's ABA on the paper's URDF
    model = load_robot("planar_2dof").model
    data = model.createData()
    for row in c[::97]:
        q, v = np.array([row["q1"], row["q2"]]), np.array([row["qd1"], row["qd2"]])
        tau = np.array([row["tau1"], row["tau2"]])
        a = pinocchio.aba(model, data, q, v, tau)
        np.testing.assert_allclose([row["qdd1"], row["qdd2"]], a, rtol=1e-9, atol=1e-9)
    # P+d: the torque is the documented law, and the slave follows the master it sees
    qm = np.c_[c["qm1"], c["qm2"]]
    q = np.c_[c["q1"], c["q2"]]
    tau = np.c_[c["tau1"], c["tau2"]]
    np.testing.assert_allclose(tau, -100 * (q - qm) - 20 * np.c_[c["qd1"], c["qd2"]], atol=1e-9)
    # it follows, behind by about P+d's lag on a ramp, K / P times the velocity
    lag = 20 / 100 * np.c_[c["qd1"], c["qd2"]][-1]
    assert np.abs(q[-1]).max() > 0.05
    np.testing.assert_allclose(qm[-1] - q[-1], lag, atol=0.3 * np.abs(lag).max())
