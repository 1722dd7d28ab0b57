"""The live link's security and watchdogs: key files, the replay window, sides with other keys
refused at start-up, the spoofing attack of issue 31 (a third process sending STATEs with the
master's address) against an unauthenticated pair (it moves the slave) and an authenticated one
(it does not), forged and replayed datagrams mid-run, a peer that changes its key mid-run, a
frozen peer, binding beyond loopback."""

from __future__ import annotations

import json
import os
import signal
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from iiobs.cli import main
from iiobs.errors import ConfigError
from iiobs.live.auth import ReplayWindow, SessionKeys, read_key, write_key
from iiobs.live.link import Link
from iiobs.live.packet import MASTER, SLAVE, Kind, StateLayout, StateWriter, encode
from iiobs.live.session import free_ports
from iiobs.logs.store import read_log
from live_sides import RELAXED, finish, running, serve

SESSION = 77


def test_key_files_are_checked_in_one_line(tmp_path, capsys):
    path = write_key(tmp_path / "lab.key")
    assert os.stat(path).st_mode & 0o777 == 0o600
    key = read_key(path)
    assert len(key) == 32 and read_key(path) == key
    with pytest.raises(ConfigError, match="exists"):
        write_key(path)
    assert read_key(write_key(path, replace=True)) != key
    cases = {
        "missing.key": (None, None, "no such file"),
        "empty.key": ("", 0o600, "is empty"),
        "open.key": ("00" * 32, 0o644, r"open to others \(mode 0644\): chmod 600"),
        "group.key": ("00" * 32, 0o640, "open to others"),
        "text.key": ("not a key at all", 0o600, "not a key in hex digits"),
        "short.key": ("ab" * 8, 0o600, "8 bytes of key, fewer than 16"),
    }
    for name, (text, mode, message) in cases.items():
        p = tmp_path / name
        if text is not None:
            p.write_text(text)
            p.chmod(mode)
        with pytest.raises(ConfigError, match=message):
            read_key(p)
    # the command line: one line, exit 2, before any scenario is set up
    assert main(["key", str(tmp_path / "new.key")]) == 0
    assert "mode 0600" in capsys.readouterr().out
    assert main(["key", str(tmp_path / "new.key")]) == 2
    assert "exists: not replaced" in capsys.readouterr().err
    for name in ("missing.key", "open.key", "empty.key"):
        assert main(["serve", "master", "--key", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"iiobs: error: key file {tmp_path / name}")
        assert main(["live", "--duration", "1", "--key", str(tmp_path / name)]) == 2
        assert f"key file {tmp_path / name}" in capsys.readouterr().err


def test_the_replay_window_takes_each_counter_once_within_its_reach():
    """Against a set of every counter taken: shuffled counters within the window are taken
    once, repeats and those older than the window refused."""
    rng = np.random.default_rng(5)
    window = ReplayWindow(64)
    taken: set[int] = set()
    newest = 0
    counters = np.concatenate([rng.permutation(np.arange(1, 40) + 40 * i) for i in range(50)])
    counters = np.concatenate([counters, rng.integers(1, 2000, 500), [0, -3, 10**18]])
    for c in counters:
        c = int(c)
        expected = c > 0 and c not in taken and c > newest - 64
        assert window.take(c) == expected, c
        if expected:
            taken.add(c)
            newest = max(newest, c)


def test_forged_and_replayed_datagrams_are_counted_by_reason():
    keys = SessionKeys(bytes(range(32)))
    a_port, b_port = free_ports(2)
    link = Link(("127.0.0.1", a_port), ("127.0.0.1", b_port), 5, "test", MASTER, keys)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", b_port))
    good = [encode(Kind.STATE, SLAVE, 5, k, 0, [0.5, 0.25], 0, k, keys.of(5)) for k in (1, 2, 3)]
    other = SessionKeys(bytes(32)).of(5)
    sent = [
        good[1],
        good[0],  # reordered: taken
        good[1],  # replayed
        encode(Kind.STATE, SLAVE, 5, 4, 0, [0.5, 0.25], 0, 4),  # no MAC
        encode(Kind.STATE, SLAVE, 5, 4, 0, [0.5, 0.25], 0, 4, other),  # another key
        good[2][:-1] + bytes([good[2][-1] ^ 1]),  # one bit of the MAC
        good[2][:30] + bytes([good[2][30] ^ 1]) + good[2][31:],  # one bit of seq
        good[2],
    ]
    try:
        for data in sent:
            peer.sendto(data, ("127.0.0.1", a_port))
        time.sleep(0.05)
        got = [p.seq for p, _ in link.receive(timeout=0.5)]
    finally:
        peer.close(), link.close()
    assert got == [2, 1, 3]
    drops = link.drop_counts()
    assert (drops["replayed"], drops["unauthenticated"], drops["forged"]) == (1, 1, 3)
    assert sum(drops.values()) == 5


@pytest.mark.parametrize("keys", [("a", "b"), ("a", None), (None, "b")])
def test_sides_with_other_keys_refuse_each_other_at_start_up(tmp_path, keys):
    """Another key, or one side without: both sides exit 2 with one line before a step."""
    files = {name: write_key(tmp_path / f"{name}.key") for name in ("a", "b")}
    ports = free_ports(2)
    procs = [
        serve(
            role,
            ports,
            tmp_path / role,
            "--duration",
            "2",
            *(["--key", str(files[k])] if k else []),
        )
        for role, k in zip(("master", "slave"), keys)
    ]
    (m_code, m_line), (s_code, s_line) = finish(*procs)
    assert (m_code, s_code) == (2, 2), (m_line, s_line)
    assert m_line.startswith("iiobs: error: the slave at 127.0.0.1:")
    assert s_line.startswith("iiobs: error: the master at 127.0.0.1:")
    expected = {
        ("a", "b"): ("authenticates with another key", "authenticates with another key"),
        ("a", None): ("sends datagrams without a MAC", "authenticates its datagrams and this"),
        (None, "b"): ("authenticates its datagrams and this", "sends datagrams without a MAC"),
    }[keys]
    assert expected[0] in m_line and expected[1] in s_line
    assert not any((tmp_path / role).exists() for role in ("master", "slave"))  # no step ran


def test_binding_beyond_loopback_needs_a_key_or_insecure(tmp_path, capsys):
    assert main(["serve", "master", "--bind", "0.0.0.0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "would bind 0.0.0.0, not loopback, without a key" in err[0]
    ports = free_ports(2)
    args = ["serve", "master", "--bind", "0.0.0.0", "--insecure", "--start-timeout", "0.3"]
    ports_args = ["--master-port", str(ports[0]), "--slave-port", str(ports[1])]
    assert main([*args, *ports_args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "iiobs: warning: the master binds 0.0.0.0 without a key (--insecure)" in err
    assert "no slave at 127.0.0.1" in err  # it ran, insecure, and waited for its peer


# ---- the attack of issue 31 ------------------------------------------------------------


def _checksum(data: bytes) -> int:
    data += b"\0" * (len(data) % 2)
    total = sum(struct.unpack(f"!{len(data) // 2}H", data))
    total = (total >> 16) + (total & 0xFFFF)
    return ~(total + (total >> 16)) & 0xFFFF


#: The attacker's datagrams' time to live: how it knows its own when it watches the link.
TTL = 61


def _spoofed(src: tuple[str, int], dst: tuple[str, int], payload: bytes) -> bytes:
    """An IPv4 UDP datagram from ``src`` (any address and port: UDP does not check) to ``dst``."""
    udp = struct.pack("!HHHH", src[1], dst[1], 8 + len(payload), 0) + payload
    ip = struct.pack(
        "!BBHHHBBH4s4s",
        0x45,
        0,
        20 + len(udp),
        0,
        0,
        TTL,
        socket.IPPROTO_UDP,
        0,
        socket.inet_aton(src[0]),
        socket.inet_aton(dst[0]),
    )
    ip = ip[:10] + struct.pack("!H", _checksum(ip)) + ip[12:]
    return ip + udp


class _Attacker:
    """A third process's worth of attack on the slave: it watches the master's datagrams to
    the slave on loopback (a packet socket), and sends the slave STATEs with the master's
    address and port as their source, the session, sequence numbers a few steps ahead of the
    master's and 0.5 rad in every joint: without a MAC, with a made-up one, re-signed with
    another key, and the master's own datagrams replayed and altered."""

    def __init__(self, master: tuple[str, int], slave: tuple[str, int], nv: int) -> None:
        self.master, self.slave, self.nv = master, slave, nv
        self.sniff = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0800))
        self.sniff.bind(("lo", 0))
        self.sniff.settimeout(0.05)
        self.raw = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)
        self.stop = threading.Event()
        self.sent = 0
        self.captured: list[bytes] = []
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _send(self, payload: bytes) -> None:
        self.raw.sendto(_spoofed(self.master, self.slave, payload), (self.slave[0], 0))
        self.sent += 1

    def _run(self) -> None:
        rng = np.random.default_rng(31)
        other = SessionKeys(bytes(32)).of(SESSION)
        y = np.full(self.nv, 0.5)
        while not self.stop.is_set():
            try:
                frame = self.sniff.recv(2048)
            except TimeoutError:
                continue
            ip = frame[14:]
            ihl = (ip[0] & 15) * 4
            if ip[9] != socket.IPPROTO_UDP or ip[8] == TTL:  # (not this attacker's own)
                continue
            sport, dport = struct.unpack_from("!HH", ip, ihl)
            if (sport, dport) != (self.master[1], self.slave[1]):
                continue
            data = bytes(ip[ihl + 8 :])
            if len(data) < 44 or data[5] != Kind.STATE:
                continue
            self.captured.append(data)
            (counter, seq), n = struct.unpack_from("<Qq", data, 20), len(self.captured)
            k, c = seq + 3, counter + 3  # a few steps ahead of the master
            # one spoofed datagram per datagram of the master's, of each kind in turn
            plain = encode(Kind.STATE, MASTER, SESSION, k, 0, y, 0, c)
            if n % 4 == 0:
                self._send(plain)  # no MAC
            elif n % 4 == 1:
                self._send(plain[:10] + b"\x10\x00" + plain[12:] + rng.bytes(16))  # a made-up MAC
            elif n % 4 == 2:
                self._send(encode(Kind.STATE, MASTER, SESSION, k, 0, y, 0, c, other))
            elif n > 50:
                self._send(self.captured[-50])  # authentic, 50 datagrams old: a replay
                altered = bytearray(data)
                altered[28:36] = struct.pack("<q", k)  # authentic, its step changed
                self._send(bytes(altered))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.sniff.close(), self.raw.close()


def _attacked_run(tmp_path: Path, keyed: bool) -> tuple[dict, np.ndarray, int]:
    """A live pair of 1.5 s on loopback under :class:`_Attacker`: the slave's timing, its
    positions, and the datagrams the attacker sent."""
    ports = free_ports(2)
    # (the attacker shares a busy test runner's cores: a timeout it cannot trip by chance)
    extra = ["--duration", "1.5", "--feedback", "state", "--timeout", "0.1", "--stale", "0.2"]
    if keyed:
        extra += ["--key", str(write_key(tmp_path / "lab.key"))]
    master = serve("master", ports, tmp_path / "m", *extra)
    slave = serve("slave", ports, tmp_path / "s", *extra)
    attacker = None
    try:
        running(master)
        running(slave)
        attacker = _Attacker(("127.0.0.1", ports[0]), ("127.0.0.1", ports[1]), 2)
        codes = finish(master, slave)
    finally:
        if attacker is not None:
            attacker.close()
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert [c for c, _ in codes] == [0, 0], [line for _, line in codes]
    timing = json.loads((tmp_path / "s" / "slave.json").read_text())["timing"]
    q = read_log(tmp_path / "s" / "slave.parquet", ["q_slave"])["q_slave"]
    return timing, q, attacker.sent


@pytest.mark.skipif(os.geteuid() != 0, reason="spoofing a source address needs raw sockets (root)")
def test_a_third_process_spoofing_the_master_moves_the_slave_only_without_a_key(tmp_path):
    from iiobs.scenario import paper_scenario, prepare_run, resolve
    from iiobs.teleop import run_batch

    simulated = run_batch([prepare_run(resolve(paper_scenario()), "state", 1.5)])[0]

    def moved(q: np.ndarray) -> float:
        return float(np.abs(q - simulated["q_slave"][: q.shape[0]]).max())

    # without a key (loopback allows it): the attack of the issue works, as it did
    timing, q, sent = _attacked_run(tmp_path / "plain", keyed=False)
    # the master's own datagrams, displaced by the attacker's (counters and steps ahead)
    assert sent > 1000 and timing["drops"]["replayed"] + timing["drops"]["duplicate"] > 300
    assert moved(q) > 0.05
    # with one: every spoofed datagram refused, counted by reason, the run as if alone
    timing, q, sent = _attacked_run(tmp_path / "keyed", keyed=True)
    drops = timing["drops"]
    assert sent > 1000 and timing["authenticated"]
    assert drops["unauthenticated"] > 200 and drops["forged"] > 700 and drops["replayed"] > 200
    assert drops["duplicate"] == drops["malformed"] == 0
    assert timing["packets"]["received"] == 1501
    assert moved(q) < 1e-3


# ---- a peer that changes its key, a frozen peer ----------------------------------------


def _fake_slave(
    ports, key: Path, steps: int, switch: int, stop: threading.Event, slow: int = 0
) -> None:
    """A slave speaking the protocol from this process: the handshake, then a STATE each
    millisecond, signed with ``key`` until step ``switch`` and with another key after; from
    step ``switch`` on, ``slow`` > 0 sends instead the step one in ``slow`` behind (a peer
    whose loop has fallen behind its clock: its datagrams come, late)."""
    from iiobs.live.handshake import slave_start

    keys = SessionKeys.from_file(key)
    link = Link(("127.0.0.1", ports[1]), ("127.0.0.1", ports[0]), None, "fake", SLAVE, keys)
    try:
        epoch, _ = slave_start(link, (2, 0.001, steps), 30)
        assert link.session is not None
        good = StateWriter(SLAVE, link.session, StateLayout(2), link.session_key())
        bad = StateWriter(SLAVE, link.session, StateLayout(2), SessionKeys(bytes(32)).of(1))
        y = np.zeros(2)
        for k in range(steps + 1):
            if stop.is_set():
                return
            time.sleep(max(0.0, (epoch + k * 1_000_000 - time.monotonic_ns()) * 1e-9))
            writer = good if k < switch or slow else bad
            step = k if k < switch or not slow else switch + (k - switch) * (slow - 1) // slow
            link.send(writer.write(step, link.next_counter(), time.monotonic_ns(), y=y))
    finally:
        link.close()


def _against_fake_slave(tmp_path: Path, stale: str, slow: int = 0) -> tuple[int, str, dict]:
    """A master (timeout 0.1 s: a fake slave in a test runner's thread may pause, it must not
    trip it by chance) against :func:`_fake_slave` changing at step 500: its exit code, its
    last line and its timing report."""
    key = write_key(tmp_path / "lab.key")
    ports = free_ports(2)
    extra = ["--duration", "3", "--key", str(key), "--timeout", "0.1", "--stale", stale]
    master = serve("master", ports, tmp_path, *extra, session=SESSION)
    stop = threading.Event()
    fake = threading.Thread(target=_fake_slave, args=(ports, key, 3000, 500, stop, slow))
    fake.start()
    try:
        ((code, line),) = finish(master)
    finally:
        stop.set()
        fake.join(timeout=10)
    return code, line, json.loads((tmp_path / "master.json").read_text())["timing"]


def test_a_peer_that_changes_its_key_mid_run_is_silent_and_the_master_holds(tmp_path):
    code, line, timing = _against_fake_slave(tmp_path, stale="0.2")
    assert code == 3, line
    assert "the slave was silent for 101 steps" in line
    assert "of its datagrams were refused meanwhile for their MAC or counter: has its key" in line
    assert 500 < timing["fault_step"] < 700 and timing["safe_state"] == "hold"
    assert timing["drops"]["forged"] >= 100
    assert [t["state"] for t in timing["transitions"]] == ["hold", "stopped"]


def test_a_peer_that_falls_behind_is_stale_though_it_still_sends(tmp_path):
    """From step 500 the fake slave's steps run at 9/10 of the clock: silence never trips,
    the staleness rule does once the newest sample is 50 ms later than the scenario's delay
    explains (the master's arrival rule for that sample)."""
    code, line, timing = _against_fake_slave(tmp_path, stale="0.05", slow=10)
    assert code == 3, line
    assert "the slave's newest sample (its step " in line and "more than the 50 ms --stale" in line
    # 51 steps late (> 50) after about 10 x 51 steps at 9/10 of the clock, with the paper's
    # d_s (at most 0.1 s) to absorb first
    assert 800 < timing["fault_step"] < 2000
    assert timing["drops"]["forged"] == 0


def test_the_watchdog_rules_on_a_known_schedule():
    """Silence and staleness, stepped by hand against a constant 5-step delay."""
    from iiobs.live.watchdog import Watchdog

    def needed(seq: int) -> int | None:  # each sample needed 5 steps after it was sent
        return seq + 5 if seq < 100 else None

    dog = Watchdog("slave", 1e-3, 0.01, 0.004, needed, grace_steps=2)
    assert dog.timeout_steps == 10 and dog.stale_steps == 4
    assert dog.check(7, 0) is None  # nothing needed yet (sample 0 at step 5), not silent
    assert "newest sample (its step -1) is 5 ms older" in dog.check(10, 0)
    for k in range(20):
        dog.heard(k, 0)
        dog.sample(k)
        assert dog.check(k, 0) is None
    dog.heard(20, 0)
    dog.sample(12)  # a reordered old sample does not make it fresher or staler
    assert dog.newest == 19
    assert dog.check(29, 3) is None  # needed[20] = 25: 4 steps late, allowed
    assert "older than the scenario's delay" in dog.check(30, 3)  # 5 > 4
    dog = Watchdog("slave", 1e-3, 0.01, 1.0, needed, grace_steps=2)
    dog.heard(20, 3)
    assert dog.check(30, 7) is None
    assert dog.check(31, 7) == (
        "the slave was silent for 11 steps (0.011 s); 4 of its datagrams were refused "
        "meanwhile for their MAC or counter: has its key changed?"
    )
    # a newest sample so old that its step is no longer kept is stale however it is allowed
    dog = Watchdog("slave", 1e-3, 1.0, 10.0, lambda seq: None if seq < 50 else seq, 2)
    dog.heard(59, 0)
    dog.sample(10)
    assert dog.check(60, 0) == (
        "the slave's newest sample (its step 10) is 0.049 s old, older than this side keeps"
    )


def test_a_frozen_slave_stops_both_sides(tmp_path):
    ports = free_ports(2)
    key = write_key(tmp_path / "lab.key")
    # the master's watchdog at its default (20 ms) is the one under test; the slave's at
    # RELAXED, so that a busy test runner pausing the master cannot trip the slave first
    master = serve("master", ports, tmp_path / "m", "--duration", "20", "--key", str(key))
    slave = serve("slave", ports, tmp_path / "s", "--duration", "20", "--key", str(key), *RELAXED)
    try:
        running(master)
        running(slave)
        time.sleep(0.3)
        slave.send_signal(signal.SIGSTOP)
        time.sleep(0.3)  # the master's 20 ms pass, it holds, says BYE and stops after 0.5 s
        slave.send_signal(signal.SIGCONT)
        (m_code, m_line), (s_code, s_line) = finish(master, slave)
    finally:
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
    assert (m_code, s_code) == (3, 3), (m_line, s_line)
    assert m_line.startswith("iiobs: the slave was silent for 21 steps")
    assert s_line.startswith("iiobs: the master ")  # silent, or its BYE: stopped
