"""Real-time scheduling of a live side (``--realtime``): what it does to the process (SCHED_FIFO,
one core, memory locked) and undoes, its refusals in one line where the system does not permit
it, and a short live pair run that way. Timing itself is measured in benchmarks/live.py."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from iiobs.errors import ConfigError
from iiobs.live import realtime
from iiobs.live.options import LiveOptions
from iiobs.live.session import free_ports
from live_sides import RELAXED

ROOT = os.geteuid() == 0


def _python(code: str, *prefix: str) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, sys.executable, "-c", code], capture_output=True, text=True)


@pytest.mark.skipif(not ROOT, reason="SCHED_FIFO needs root here")
def test_entering_and_leaving_real_time():
    done = _python(
        "import os\n"
        "from iiobs.live.realtime import enter, leave\n"
        "from iiobs.live.realtime import locked_bytes as locked\n"
        "before = os.sched_getaffinity(0)\n"
        "rt = enter(10, max(before))\n"
        "print(os.sched_getscheduler(0) == os.SCHED_FIFO, os.sched_getparam(0).sched_priority,\n"
        "      sorted(os.sched_getaffinity(0)) == [max(before)], locked() >= 32 << 20)\n"
        "leave(rt)\n"
        "print(os.sched_getscheduler(0) == os.SCHED_OTHER, os.sched_getaffinity(0) == before,\n"
        "      locked() == 0)\n"
    )
    assert done.stdout.split() == ["True", "10", "True", "True", "True", "True", "True"], (
        done.stderr
    )


@pytest.mark.skipif(
    not ROOT or shutil.which("setpriv") is None or shutil.which("prlimit") is None,
    reason="needs root to take CAP_SYS_NICE away from a child",
)
def test_real_time_is_refused_in_one_line_where_not_permitted():
    done = _python(
        "import os\n"
        "from iiobs.errors import ConfigError\n"
        "from iiobs.live.realtime import enter\n"
        "before = os.sched_getaffinity(0)\n"
        "try:\n"
        "    enter(80, min(before))\n"
        "except ConfigError as exc:\n"
        "    print(exc)\n"
        "print(os.sched_getscheduler(0) == os.SCHED_OTHER, os.sched_getaffinity(0) == before)\n",
        # root without CAP_SYS_NICE and an rtprio limit of 0 (rather than another user, who
        # may not read a checkout made with mktemp -d)
        "prlimit",
        "--rtprio=0:0",
        "setpriv",
        "--bounding-set=-sys_nice",
        "--inh-caps=-sys_nice",
    )
    refusal, unchanged = done.stdout.strip().splitlines()
    assert refusal.startswith("--realtime: SCHED_FIFO at priority 80 is not permitted here")
    assert "rtprio limit 0" in refusal
    assert unchanged == "True True"  # nothing left half done


def test_a_memory_lock_refused_is_one_line_and_undone(monkeypatch):
    class Libc:
        def mallopt(self, *_):
            return 1

        def mlockall(self, _):
            return -1

        def munlockall(self):
            return 0

    calls = []
    monkeypatch.setattr(realtime, "_libc", Libc)
    monkeypatch.setattr(os, "sched_setscheduler", lambda *a: calls.append(a[1]))
    monkeypatch.setattr(os, "sched_setaffinity", lambda *a: calls.append(set(a[1])))
    before = os.sched_getaffinity(0)
    with pytest.raises(ConfigError, match=r"--realtime: mlockall refused \(.*memlock limit"):
        realtime.enter(50, min(before))
    assert calls == [{min(before)}, os.SCHED_FIFO, os.SCHED_OTHER, set(before)]


def test_real_time_options_are_checked():
    with pytest.raises(ConfigError, match="--pacing spin would keep a core busy"):
        LiveOptions("master", realtime=True, pacing="spin")
    for priority in (0, 100):
        with pytest.raises(ConfigError, match="priority must be in 1..99"):
            LiveOptions("master", priority=priority)
    missing = max(realtime.cores()) + 1
    with pytest.raises(ConfigError, match=f"--cpu {missing}: this process may run on cores"):
        realtime.enter(10, missing)
    assert realtime.core_of(0) != realtime.core_of(1) or len(realtime.cores()) == 1


@pytest.mark.skipif(not ROOT, reason="SCHED_FIFO needs root here")
def test_a_live_pair_runs_real_time(tmp_path):
    ports = free_ports(2)
    net = ["--master-port", str(ports[0]), "--slave-port", str(ports[1]), "--session", "5"]
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "iiobs.cli", "serve", role, "--duration", "1", "--realtime"]
            + ["--priority", "20", *net, *RELAXED, "--out", str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for role in ("master", "slave")
    ]
    said = [p.communicate(timeout=90) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], said
    cores = set()
    for role in ("master", "slave"):
        timing = json.loads((tmp_path / f"{role}.json").read_text())["timing"]
        rt = timing["realtime"]
        assert (rt["policy"], rt["priority"]) == ("SCHED_FIFO", 20) and rt["locked_bytes"] > 0
        cores.add(rt["cpu"])
        assert timing["packets"]["received"] == 1001
    assert cores == {realtime.core_of(0), realtime.core_of(1)}
