"""iiobs schema: the JSON schema of a scenario or sweep file, for editors and docs."""

from __future__ import annotations

import argparse
import json

from ..paths import output_file


def add_parser(sub) -> None:
    p = sub.add_parser(
        "schema", help="the JSON schema of scenario or sweep files (keys, defaults, units)"
    )
    p.add_argument("file", choices=("scenario", "sweep"), help="which file's schema")
    p.add_argument("--out", help="write it to this file (default: print it)")
    p.set_defaults(func=handle)


def schema_text(kind: str) -> str:
    from ..schema import json_schema

    if kind == "scenario":
        from ..scenario import ScenarioFile

        return json.dumps(json_schema(ScenarioFile, "iiobs scenario file"), indent=2) + "\n"
    from ..studies.sweep.grid import SweepFile

    return json.dumps(json_schema(SweepFile, "iiobs sweep file"), indent=2) + "\n"


def handle(args: argparse.Namespace) -> int:
    text = schema_text(args.file)
    if args.out is None:
        print(text, end="")
        return 0
    path = output_file(args.out, suffix=".json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"wrote {path}")
    return 0
