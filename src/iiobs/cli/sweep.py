"""iiobs sweep: a grid of runs from a TOML file, on a process pool or Dask, resumable."""

from __future__ import annotations

import argparse

from ..errors import ConfigError
from ..paths import output_folder


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="a grid of runs from a TOML file: process pool or Dask, "
        "resumable, summarised over seeds",
    )
    p.add_argument("sweep", help="the sweep TOML (axes, metrics; see docs/sweep.md)")
    p.add_argument("--out", required=True, help="output folder (runs/, summary.csv, summary.md)")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster: a scheduler address (tcp://host:8786), or "
        "'local' for a LocalCluster of --workers processes",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..studies.sweep import load_sweep, run_sweep, write_summary

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    out = output_folder(args.out)
    sweep = load_sweep(args.sweep)
    results = run_sweep(sweep, out, workers=args.workers, dask=args.dask)
    paths = write_summary(sweep, results, out)
    diverged = sum(d["status"] == "diverged" for d in results)
    failed = sum(d["status"] == "failed" for d in results)
    print((out / "summary.md").read_text(), end="")
    print(
        f"wrote {len(results)} point results to {out}/runs/ ({diverged} diverged, {failed} "
        f"failed), {', '.join(p.name for p in paths)}"
    )
    return 0
