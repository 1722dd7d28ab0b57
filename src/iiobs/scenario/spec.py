"""Scenario files: the TOML schema, parsing and checking a scenario table, and the shipped and
default scenarios.

The paper's Section V is ``iiobs/scenarios/paper.toml`` (what ``iiobs run`` runs with no
file). For a robot SOURCE, ``iiobs/scenarios/<name>.toml`` is used when it ships, else
:func:`arm_scenario` builds one from the model: end-effector force along the most mobile world
axis at the start, a wall a little beyond the start, gravity on and compensated, bounds
estimated, gains scaled to inertia.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..estimators import KINDS, check_knobs
from ..realism import Realism, realism_from_table
from ..schema import (
    BOOL,
    OPT_STR,
    POS,
    REQUIRED,
    STR,
    VEC3,
    is_num,
    nonneg_num_or_vec,
    num_or,
    num_vec_or,
    read_toml,
    section,
    vec_or,
)

#: The scenarios shipped with iiobs (``iiobs/scenarios/*.toml``).
SCENARIO_DIR = Path(__file__).parents[1] / "scenarios"
FEEDBACKS = tuple(KINDS)

#: section -> key -> (default, validator, what it must be)
SCHEMA: dict[str, dict[str, tuple]] = {
    "": {"name": ("scenario", STR, "a string"), "duration": (40.0, POS, "a number > 0")},
    "robots": {
        "master": (REQUIRED, STR, "a URDF path or robot name"),
        "slave": (None, OPT_STR, "a URDF path or robot name"),
        "locked_joints": (
            [],
            lambda v: isinstance(v, list) and all(map(STR, v)),
            "a list of joint names",
        ),
        "frame": (None, OPT_STR, "a frame name"),
        "chain": (
            None,
            lambda v: v is None or (isinstance(v, str) and ":" in v),
            "'ROOT:TIP' (link or frame names)",
        ),
        "armature": (0.0, nonneg_num_or_vec, "a number or a list of numbers >= 0 (kg m^2)"),
        "gravity": (True, BOOL, "true or false"),
    },
    "initial": {
        "q_master": ("reference", vec_or("reference"), "'reference' or a list of numbers"),
        "q_slave": ("reference", vec_or("reference"), "'reference' or a list of numbers"),
        "v_master": ("zero", vec_or("zero"), "'zero' or a list of numbers"),
        "v_slave": ("zero", vec_or("zero"), "'zero' or a list of numbers"),
    },
    "control": {
        "rate_hz": (1000.0, POS, "a number > 0"),
        "plant_dt": ("auto", num_or("auto"), "'auto' or a number > 0"),
        "integrator": (
            "rk4",
            lambda v: v in ("rk4", "semi_implicit_euler"),
            "'rk4' or 'semi_implicit_euler'",
        ),
        "p": (
            100.0,
            num_vec_or("inertia", "effective_inertia"),
            "a number, a list, 'inertia' or 'effective_inertia'",
        ),
        "bandwidth": (10.0, POS, "a number > 0 (rad/s)"),
        "k_master": ("eq14", num_vec_or("eq14"), "a number, a list, or 'eq14'"),
        "k_slave": ("eq14", num_vec_or("eq14"), "a number, a list, or 'eq14'"),
        "omega_master": (50.0, POS, "a number > 0"),
        "omega_slave": (50.0, POS, "a number > 0"),
        "alpha_master": (4.0, lambda v: is_num(v) and v > 1, "a number > 1"),
        "alpha_slave": (4.0, lambda v: is_num(v) and v > 1, "a number > 1"),
        "log_every": (1, lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
    },
    "observer": {
        "bounds": (
            "estimate",
            lambda v: v == "estimate" or isinstance(v, dict),
            "'estimate' or {lam1, lam2, c}",
        ),
        "margin": (0.05, lambda v: is_num(v) and 0 <= v < 1, "a fraction in [0, 1)"),
        "budget": (
            "none",
            lambda v: v == "none" or (is_num(v) and v > 0),
            "'none' or a number > 0 (s, for estimating the bounds)",
        ),
        "cr": (1.0, POS, "a number > 0"),
        "kr": (5.0, POS, "a number > 0"),
        "eps": (0.1, lambda v: is_num(v) and 0 < v < 1, "a number in (0, 1)"),
        "r0": (2.0, POS, "a number > 0"),
        "xh0_master": ("zero", vec_or("zero"), "'zero' or a list of numbers"),
        "xh0_slave": ("zero", vec_or("zero"), "'zero' or a list of numbers"),
        "kx_max": ("none", num_or("none", "rate"), "'none', 'rate' or a number > 0"),
        "measure_interaction": (True, BOOL, "true or false"),
    },
    "delay.master": {},
    "delay.slave": {},
    "human": {
        "enabled": (True, BOOL, "true or false"),
        "axis": ("auto", lambda v: v == "auto" or VEC3(v), "'auto' or a 3-vector"),
        "amplitude": ("auto", num_or("auto"), "'auto' or a number (N)"),
        "offset": ("auto", num_or("auto"), "'auto' or a number (N)"),
        "frequency_hz": (1.0 / 40.0, POS, "a number > 0"),
        "acceleration": (0.8, POS, "a number > 0 (m/s^2, for amplitude = 'auto')"),
    },
    "wall": {
        "enabled": (True, BOOL, "true or false"),
        "point": ("auto", lambda v: v == "auto" or VEC3(v), "'auto' or a 3-vector"),
        "normal": ("human", lambda v: v == "human" or VEC3(v), "'human' or a 3-vector"),
        "offset": (0.05, lambda v: is_num(v), "a number (m beyond the slave's start)"),
        "stiffness": (1000.0, lambda v: is_num(v) and v >= 0, "a number >= 0 (N/m)"),
        "damping": (100.0, lambda v: is_num(v) and v >= 0, "a number >= 0 (N s/m)"),
    },
}

DELAY_SCHEMA: dict[str, dict[str, tuple]] = {
    "constant": {"delay": (0.0, lambda v: is_num(v) and v >= 0, "a number >= 0 (s)")},
    "sinusoidal": {
        "mean": (REQUIRED, lambda v: is_num(v) and v >= 0, "a number >= 0 (s)"),
        "amplitude": (REQUIRED, lambda v: is_num(v) and v >= 0, "a number >= 0 (s)"),
        "frequency_hz": (0.5, lambda v: is_num(v) and v >= 0, "a number >= 0"),
        "phase": (0.0, is_num, "a number (rad)"),
    },
    "jitter": {
        "mean": (REQUIRED, lambda v: is_num(v) and v >= 0, "a number >= 0 (s)"),
        "amplitude": (REQUIRED, lambda v: is_num(v) and v >= 0, "a number >= 0 (s)"),
        "bandwidth_hz": (2.0, POS, "a number > 0"),
        "components": (6, lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        "seed": (0, lambda v: isinstance(v, int), "an integer"),
    },
    "trace": {"file": (REQUIRED, STR, "a CSV file of (time, delay)")},
}


@dataclass
class Scenario:
    """A resolved scenario: every section's values, defaults filled in."""

    values: dict[str, dict[str, Any]]
    source: str
    #: the [realism] table as given (checked when the scenario is parsed), so that a preset
    #: or seed can be changed over it
    realism_table: dict = field(default_factory=dict)
    #: estimator -> knob -> value: the [knobs.NAME] tables (e.g. a tuning's result)
    knobs: dict = field(default_factory=dict)

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.values[section]

    @property
    def name(self) -> str:
        return self.values[""]["name"]

    @property
    def realism(self) -> Realism:
        """The [realism] table's values: its preset's, overridden by its own keys."""
        return realism_from_table(self.realism_table, self.source)

    def with_realism(self, preset: str | None = None, seed: int | None = None) -> Scenario:
        """The same scenario under another realism preset (its own [realism] keys still
        override the preset's values) or seed."""
        table = dict(self.realism_table)
        if seed is not None:
            table["seed"] = seed
        if preset is not None:
            table["preset"] = preset
        realism_from_table(table, self.source)  # refused here, not at the first run
        return replace(
            self,
            values=copy.deepcopy(self.values),
            realism_table=table,
            knobs=copy.deepcopy(self.knobs),
        )


def scenario_data(scenario: Scenario) -> dict:
    """The scenario as the table :func:`parse_scenario` reads (every default filled in): what
    a sweep point records, and where its axis values are set."""
    data = copy.deepcopy(scenario.values[""])
    for name, values in scenario.values.items():
        if name and not name.startswith("delay."):
            data[name] = copy.deepcopy(values)
    data["delay"] = {
        side: copy.deepcopy(scenario.values[f"delay.{side}"]) for side in ("master", "slave")
    }
    data["realism"] = copy.deepcopy(scenario.realism_table)
    data["knobs"] = copy.deepcopy(scenario.knobs)
    return _drop_none(data)


def _drop_none(table: dict) -> dict:
    """TOML has no null: an unset optional key is an absent key."""
    return {
        k: _drop_none(v) if isinstance(v, dict) else v for k, v in table.items() if v is not None
    }


def parse_scenario(data: dict, source: str) -> Scenario:
    """Validate a scenario table (as read from TOML): unknown keys and bad values are errors."""
    sections = {k: v for k, v in data.items() if isinstance(v, dict)}
    top = {k: v for k, v in data.items() if not isinstance(v, dict)}
    delays = sections.pop("delay", {})
    realism_table = sections.pop("realism", {})
    knobs = parse_knobs(sections.pop("knobs", {}), source)
    known = set(SCHEMA) - {"", "delay.master", "delay.slave"}
    for key in sections:
        if key not in known:
            raise ConfigError(
                f"{source}: unknown section [{key}] (allowed: "
                f"{', '.join(sorted(known | {'delay', 'knobs', 'realism'}))})"
            )
    values = {"": section(top, SCHEMA[""], "top level", source)}
    for name in known:
        values[name] = section(sections.get(name, {}), SCHEMA[name], name, source)
    if not isinstance(delays, dict) or set(delays) - {"master", "slave"}:
        raise ConfigError(f"{source}: [delay] takes only [delay.master] and [delay.slave]")
    for side in ("master", "slave"):
        table = dict(delays.get(side, {"kind": "constant", "delay": 0.0}))
        kind = table.pop("kind", None)
        if kind not in DELAY_SCHEMA:
            raise ConfigError(
                f"{source}: [delay.{side}] kind must be one of "
                f"{', '.join(DELAY_SCHEMA)}, got {kind!r}"
            )
        values[f"delay.{side}"] = {
            "kind": kind,
            **section(table, DELAY_SCHEMA[kind], f"delay.{side}", source),
        }
    realism_from_table(realism_table, source)  # bad values refused at load
    return Scenario(values, source, copy.deepcopy(realism_table), knobs)


def parse_knobs(table: dict, source: str) -> dict[str, dict[str, float]]:
    """[knobs.NAME] tables: each estimator's knobs, checked against the registry."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [knobs] must hold tables [knobs.NAME]")
    out = {}
    for name, knobs in table.items():
        if name not in KINDS:
            raise ConfigError(
                f"{source}: [knobs.{name}]: unknown estimator (choose from {', '.join(KINDS)})"
            )
        if not isinstance(knobs, dict):
            raise ConfigError(f"{source}: [knobs.{name}] must be a table")
        check_knobs(name, knobs, f"{source}: [knobs.{name}] ")
        out[name] = {k: float(v) for k, v in knobs.items()}
    return out


def load_scenario(path: str | Path) -> Scenario:
    return parse_scenario(read_toml(path, "scenario file"), str(path))


def paper_scenario() -> Scenario:
    """Section V of the paper, from the shipped ``iiobs/scenarios/paper.toml``."""
    return load_scenario(SCENARIO_DIR / "paper.toml")


def arm_scenario(source: str) -> Scenario:
    """The default scenario for a robot: its shipped ``iiobs/scenarios/<name>.toml``, or one built
    from the model (auto force axis and amplitude, wall beyond the start, estimated bounds,
    gains scaled to the arm's inertia, the paper's delays)."""
    shipped = SCENARIO_DIR / f"{Path(source).stem}.toml"
    if shipped.is_file() and not Path(source).is_file():
        return load_scenario(shipped)
    data = dict(_arm_defaults(), name=Path(source).stem)
    data["robots"] = {"master": str(source)}
    return parse_scenario(data, f"default scenario for {source}")


def _arm_defaults() -> dict:
    paper = read_toml(SCENARIO_DIR / "paper.toml", "scenario file")
    return {
        "duration": paper["duration"],
        "delay": paper["delay"],
        "control": {"p": "inertia", "k_master": "eq14", "k_slave": "eq14"},
        "observer": {"bounds": "estimate"},
    }
