"""Live teleoperation on this machine, timed: ``python benchmarks/live.py [--duration S]``.

Runs ``iiobs live`` (master and slave as two processes over loopback UDP) and prints, then
writes into the "Live teleoperation" section of benchmarks/RESULTS.md, five tables:

1. the three pacings (hybrid, sleep, spin) on the paper's scenario with the observer;
2. the paper's scenario for its full 40 s, state feedback and the observer, against the
   simulated run of the same scenario;
3. a 7-DOF pair (two Pandas, their shipped scenario) at 1 kHz, the same way;
4. the live view's cost (``--view``: a MeshCat server and 30 frames a second), paper and Panda;
5. the paper's scenario under CPU load: 1, 2 and 4 busy processes on the 2 cores, bounded by
   the run's duration;

and, in a section of its own (alone with ``--part network``), the paper's scenario through an
emulated network (``iiobs live --network``): latencies of 1 to 50 ms, jitter, loss.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SECTION = "## Live teleoperation (two processes over loopback UDP)"
BUSY = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n"


def live(out: Path, *args: str) -> dict:
    cmd = [sys.executable, "-m", "iiobs.cli", "live", *args, "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()}")
    return json.loads((out / "timing.json").read_text())["runs"]


def _side_cells(side: dict) -> list[str]:
    return [
        f"{side['achieved_rate_hz']:.2f}",
        f"{side['step_us']['p50']:.0f} / {side['step_us']['p99']:.0f}",
        f"{side['wake_late_us']['p99']:.0f}",
        f"{side['deadline_misses']} ({100 * side['deadline_miss_fraction']:.2f} %)",
        f"{side['one_way_latency_us']['p50']:.0f} / {side['one_way_latency_us']['p99']:.0f}",
        f"{side['packets']['late']}",
    ]


SIDE_HEAD = (
    "rate (Hz) | step p50 / p99 (us) | wake-up late p99 (us) | deadline misses | "
    "latency p50 / p99 (us) | late packets"
)


def _versus(entry: dict) -> list[str]:
    c = entry["versus_simulated"]
    contact = c["contact_time"]
    return [
        f"{c['sync_error_max']['live']:.4f} / {c['sync_error_max']['simulated']:.4f}",
        "—" if contact["live"] is None else f"{contact['live']:.3f} / {contact['simulated']:.3f}",
        f"{c['q_rms_difference_rad']:.2e}",
    ]


NETWORK_SECTION = "## Live teleoperation through an emulated network"
#: DELAY_MS,JITTER_MS,LOSS of the emulated networks (the first: none, loopback as it is).
NETWORKS = (None, "1,0.5", "5,2", "20,5,0.01", "50,10,0.05")


def network_table(short: float, tmp: Path) -> str:
    """The paper's scenario, observer, through each of :data:`NETWORKS`."""
    lines = [
        NETWORK_SECTION,
        "",
        f"`python benchmarks/live.py --part network` on {time.strftime('%Y-%m-%d')}: the "
        f"paper's scenario with the observer, {short:g} s, the sides exchanging datagrams "
        "through a relay (`iiobs live --network DELAY_MS,JITTER_MS,LOSS`) that holds each "
        "for DELAY + U(0, JITTER) and loses LOSS of them, in both directions.",
        "",
        "| network | latency p50 / p99 (ms) | lost | reordered (dropped) | late packets | "
        "most steps late | clock offset error (us, bound) | sync max live / sim (rad) | "
        "contact live / sim (s) | q RMS live - sim (rad) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for net in NETWORKS:
        extra = [] if net is None else ["--network", net]
        runs = live(tmp / f"net{net}", "--duration", str(short), "--feedback", "observer", *extra)
        entry = runs["observer"]
        sides = entry["sides"].values()
        lat = [s["one_way_latency_us"] for s in sides]
        packets = [s["packets"] for s in sides]
        clock = next(iter(sides))["clock"]
        c = entry["versus_simulated"]
        total = {k: sum(p[k] for p in packets) for k in ("lost", "reordered", "reordered_dropped")}
        lines.append(
            f"| {net or 'none (loopback)'} | "
            + " / ".join(f"{max(x[p] for x in lat) * 1e-3:.2f}" for p in ("p50", "p99"))
            + f" | {total['lost']} | {total['reordered']} ({total['reordered_dropped']})"
            f" | {sum(p['late'] for p in packets)} | {max(p['late_steps_max'] for p in packets)} | "
            f"{abs(clock['offset_ns']) * 1e-3:.1f} ({clock['error_bound_ns'] * 1e-3:.1f}) | "
            f"{c['sync_error_max']['live']:.4f} / {c['sync_error_max']['simulated']:.4f} | "
            f"{_versus(entry)[1]} | {c['q_rms_difference_rad']:.2e} |"
        )
    return "\n".join(lines) + "\n"


def write_section(header: str, text: str) -> None:
    """Put ``text`` as RESULTS.md's section ``header`` (replacing an older one; a new one goes
    before "First contact", which its own script keeps last)."""
    results = HERE / "RESULTS.md"
    old = results.read_text()
    if header in old:
        before, rest = old.split(header, 1)
        after = rest[rest.find("\n## ") + 1 :] if "\n## " in rest else ""
    else:
        cut = old.find("## First contact")
        before, after = (old, "") if cut < 0 else (old[:cut], old[cut:])
    results.write_text(before.rstrip() + "\n\n" + text + ("\n" + after if after else ""))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=40.0, help="seconds of the long runs")
    parser.add_argument("--short", type=float, default=10.0, help="seconds of the others")
    parser.add_argument(
        "--part", choices=["all", "network"], default="all", help="network: its table only"
    )
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="iiobs-live-"))
    if args.part == "all":
        text = tables(args.duration, args.short, tmp)
        print(text)
        write_section(SECTION, text)
    text = network_table(args.short, tmp)
    print(text)
    write_section(NETWORK_SECTION, text)
    return 0


def tables(duration: float, short: float, tmp: Path) -> str:
    """The first five tables (see the module docstring)."""
    lines = [
        SECTION,
        "",
        f"`python benchmarks/live.py` on {time.strftime('%Y-%m-%d')} ({os.cpu_count()} cores): "
        "each side's rate, its step's work (wake-up to the datagram sent), how late it woke, "
        "deadline misses (work ending after the next deadline), the one-way latency (kernel "
        "stamps) and the packets that arrived after the step at which the simulation uses "
        "them.",
        "",
        "### Pacing (the paper's scenario, observer, per side)",
        "",
        f"| pacing | side | {SIDE_HEAD} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for pacing in ("hybrid", "sleep", "spin"):
        runs = live(
            tmp / pacing,
            "--duration",
            str(short),
            "--feedback",
            "observer",
            "--pacing",
            pacing,
            "--no-compare",
        )
        for role, side in runs["observer"]["sides"].items():
            lines.append(f"| {pacing} | {role} | " + " | ".join(_side_cells(side)) + " |")
    for title, source in (("the paper's scenario", None), ("two Pandas (7 DOF)", "panda")):
        lines += [
            "",
            f"### {title}, {duration:g} s at 1 kHz",
            "",
            f"| feedback | side | {SIDE_HEAD} | sync max live / sim (rad) | "
            "contact live / sim (s) | q RMS live - sim (rad) |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        extra = [source] if source else []
        runs = live(tmp / (source or "paper"), *extra, "--duration", str(duration))
        for fb, entry in runs.items():
            for role, side in entry["sides"].items():
                cells = _side_cells(side) + (_versus(entry) if role == "master" else ["", "", ""])
                lines.append(f"| {fb} | {role} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"### With the live view (--view), observer, {short:g} s",
        "",
        f"| pair | side | {SIDE_HEAD} | frames shown |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for source in (None, "panda"):
        extra = [source] if source else []
        out = tmp / f"view_{source or 'paper'}"
        runs = live(
            out,
            *extra,
            "--duration",
            str(short),
            "--feedback",
            "observer",
            "--view",
            "--no-compare",
        )
        frames = json.loads((out / "timing.json").read_text())["view"]["frames"]
        for role, side in runs["observer"]["sides"].items():
            cells = _side_cells(side) + [str(frames) if role == "master" else ""]
            lines.append(f"| {source or 'paper'} | {role} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"### Under CPU load (the paper's scenario, observer, {short:g} s)",
        "",
        f"| busy processes | side | {SIDE_HEAD} | sync max live / sim (rad) | "
        "contact live / sim (s) | q RMS live - sim (rad) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for busy in (0, 1, 2, 4):
        load = [
            subprocess.Popen([sys.executable, "-c", BUSY.format(s=short + 15)]) for _ in range(busy)
        ]
        try:
            runs = live(tmp / f"busy{busy}", "--duration", str(short), "--feedback", "observer")
        finally:
            for p in load:
                p.kill()
        entry = runs["observer"]
        for role, side in entry["sides"].items():
            cells = _side_cells(side) + (_versus(entry) if role == "master" else ["", "", ""])
            lines.append(f"| {busy} | {role} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
