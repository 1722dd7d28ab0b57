"""A sweep's results aggregated over seeds: summary.csv, summary.md and figures.

For each group (the values of every axis but ``seed``, or the sweep's ``group_by``) and
metric: the number of finished points, mean, standard deviation and the 95 % interval of the
mean (Student's t over the seeds); diverged and failed points are counted per group, never averaged.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from scipy import stats

from .grid import Sweep

SUMMARY_COLUMNS = ("n", "diverged", "failed", "mean", "std", "ci95_low", "ci95_high")


def aggregate(sweep: Sweep, results: list[dict]) -> list[dict]:
    """One row per group and metric, in the sweep's order of groups."""
    groups: dict[tuple, list[dict]] = {}
    for doc in results:
        key = tuple(doc["values"][a] for a in sweep.group_by)
        groups.setdefault(key, []).append(doc)
    rows = []
    for key, docs in groups.items():
        ok = [d for d in docs if d["status"] == "ok"]
        for metric in sweep.metrics:
            values = np.array(
                [d["metrics"][metric] for d in ok if d["metrics"].get(metric) is not None], float
            )
            row = dict(
                zip(sweep.group_by, key),
                metric=metric,
                n=int(values.size),
                diverged=sum(d["status"] == "diverged" for d in docs),
                failed=sum(d["status"] == "failed" for d in docs),
            )
            row.update(_interval(values))
            rows.append(row)
    return rows


def _interval(values: np.ndarray) -> dict:
    if values.size == 0:
        return {"mean": None, "std": None, "ci95_low": None, "ci95_high": None}
    mean = float(values.mean())
    if values.size == 1:
        return {"mean": mean, "std": None, "ci95_low": None, "ci95_high": None}
    std = float(values.std(ddof=1))
    half = float(stats.t.ppf(0.975, values.size - 1)) * std / math.sqrt(values.size)
    return {"mean": mean, "std": std, "ci95_low": mean - half, "ci95_high": mean + half}


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def write_summary(sweep: Sweep, results: list[dict], out: str | Path) -> list[Path]:
    """summary.csv (one row per group and metric), summary.md (a table per metric) and one
    figure per metric; returns the paths."""
    out = Path(out)
    rows = aggregate(sweep, results)
    columns = (*sweep.group_by, "metric", *SUMMARY_COLUMNS)
    csv_path = out / "summary.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    diverged = [d for d in results if d["status"] == "diverged"]
    failed = [d for d in results if d["status"] == "failed"]
    lines = [
        f"# Sweep {sweep.name}",
        "",
        f"{len(results)} points ({len(diverged)} diverged, {len(failed)} failed) from "
        f"`{sweep.source}`; axes: "
        + "; ".join(f"{a} ({len(v)})" for a, v in sweep.axes.items())
        + ". Mean, standard deviation and 95 % interval of the mean over the points of "
        "each group (Student's t).",
        "",
    ]
    for metric in sweep.metrics:
        lines += [
            f"## {metric}",
            "",
            "| "
            + " | ".join(
                (*sweep.group_by, "n", "diverged", "failed", "mean", "std", "95 % interval")
            )
            + " |",
            "|" + "---|" * (len(sweep.group_by) + 6),
        ]
        for r in (r for r in rows if r["metric"] == metric):
            ci = "" if r["ci95_low"] is None else f"[{_fmt(r['ci95_low'])}, {_fmt(r['ci95_high'])}]"
            lines.append(
                "| "
                + " | ".join(
                    [
                        *(_fmt(r[a]) for a in sweep.group_by),
                        str(r["n"]),
                        str(r["diverged"]),
                        str(r["failed"]),
                        _fmt(r["mean"]),
                        _fmt(r["std"]),
                        ci,
                    ]
                )
                + " |"
            )
        lines.append("")
    for title, docs in (("Diverged points", diverged), ("Failed points", failed)):
        if docs:
            lines += [f"## {title}", ""]
            lines += [f"- `{d['key']}`: {d['reason']}" for d in docs]
            lines.append("")
    md_path = out / "summary.md"
    md_path.write_text("\n".join(lines))
    return [csv_path, md_path, *figures(sweep, rows, out)]


def figures(sweep: Sweep, rows: list[dict], out: Path) -> list[Path]:
    """Per metric: the metric against the first grouping axis (realism when it is one), one
    line per estimator (or the second axis), one panel per robot (or the third), with 95 %
    intervals as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes = list(sweep.group_by)
    if not axes:
        return []
    x_axis = "realism" if "realism" in axes else axes[0]
    rest = [a for a in axes if a != x_axis]
    hue = "estimator" if "estimator" in rest else (rest[0] if rest else None)
    panel = next((a for a in rest if a != hue), None)
    panels = sweep.axes[panel] if panel else [None]
    xs = sweep.axes[x_axis]
    paths = []
    for metric in sweep.metrics:
        # a log scale only where there is something positive to show on it
        positive = any((r["mean"] or 0) > 0 for r in rows if r["metric"] == metric)
        fig, grid = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4), squeeze=False)
        for ax, pv in zip(grid[0], panels):
            for i, hv in enumerate(sweep.axes[hue] if hue else [None]):

                def match(r, hv=hv, pv=pv, metric=metric):
                    return (
                        r["metric"] == metric
                        and (hue is None or r[hue] == hv)
                        and (panel is None or r[panel] == pv)
                    )

                sel = {r[x_axis]: r for r in rows if match(r)}
                mean = [
                    sel[x]["mean"] if x in sel and sel[x]["mean"] is not None else np.nan
                    for x in xs
                ]
                low = [
                    sel[x]["ci95_low"] if x in sel and sel[x]["ci95_low"] is not None else m
                    for x, m in zip(xs, mean)
                ]
                high = [
                    sel[x]["ci95_high"] if x in sel and sel[x]["ci95_high"] is not None else m
                    for x, m in zip(xs, mean)
                ]
                err = np.array([np.subtract(mean, low), np.subtract(high, mean)])
                ax.errorbar(
                    np.arange(len(xs)) + 0.06 * i,
                    mean,
                    yerr=err,
                    marker="o",
                    capsize=3,
                    label=str(hv) if hue else metric,
                    color=f"C{i % 10}",
                )
            ax.set_xticks(range(len(xs)), [str(x) for x in xs])
            ax.set_xlabel(x_axis)
            ax.set_title(f"{panel} {pv}" if panel else sweep.name, fontsize=10)
            ax.grid(alpha=0.3)
            if metric.startswith("est_error") and positive:
                ax.set_yscale("log")
        grid[0][0].set_ylabel(metric)
        grid[0][-1].legend(fontsize=7)
        fig.tight_layout()
        path = out / f"summary_{metric}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
