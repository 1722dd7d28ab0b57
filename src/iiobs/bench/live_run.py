"""A long live run as a user runs it: ``iiobs live panda --duration SECONDS --feedback
observer`` (two ``iiobs serve`` processes on loopback, each appending its log as it runs; then
the session merges them, runs the simulated run it compares with and writes the run folder),
in a fresh process: each side's peak memory and the session process's own (from its
``timing.json``), the wall time against the simulated duration and the bytes per simulated
second of each side's files."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from ..live.sidelog import timing_stem
from ..logs.store import SUFFIX
from .long_run import ROBOT, bytes_of, measured

#: The sides' watchdogs: the bench measures memory and time on a shared machine, whose pauses
#: can pass the 20 ms a real arm allows and would end the run in its safe state.
WATCHDOGS = ["--timeout", "0.2", "--stale", "0.2"]
FEEDBACK = "observer"
ROLES = ("master", "slave")


def live_run(seconds: float) -> dict:
    """``iiobs live`` in a fresh process for ``seconds`` simulated: its wall time (s) and ratio
    to ``seconds``, the session's peak RSS, and per side its peak RSS (MB), the steps it ran
    and missed, and the bytes per simulated second of its log (``ROLE.parquet``) and of its
    timing log (``ROLE.timing.parquet``)."""
    command = [sys.executable, "-m", "iiobs.cli", "live", ROBOT, "--duration", str(seconds)]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        ran = measured([*command, "--feedback", FEEDBACK, *WATCHDOGS, "--out", tmp])
        timing = json.loads((out / "timing.json").read_text())
        report = timing["runs"][FEEDBACK]
        folder = out / "live" / FEEDBACK
        sides = {
            role: {
                "peak_rss_mb": report["sides"][role]["peak_rss_mb"],
                "steps_run": report["sides"][role]["steps_run"],
                "deadline_misses": report["sides"][role]["deadline_misses"],
                "log_bytes_per_s": bytes_of(folder / f"{role}.parquet") / seconds,
                "timing_bytes_per_s": bytes_of(folder / f"{timing_stem(role)}{SUFFIX}") / seconds,
            }
            for role in ROLES
        }
    return {
        "seconds": seconds,
        "wall_s": ran["wall_s"],
        "wall_ratio": ran["wall_s"] / seconds,
        "session_peak_rss_mb": timing["session_peak_rss_mb"],
        "sides": sides,
    }
