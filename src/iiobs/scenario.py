"""Scenarios: a teleoperation setup as a TOML file, resolved against the robots and run.

The paper's Section V is ``iiobs/scenarios/paper.toml`` (what ``iiobs run`` runs with no file). For a
robot SOURCE, ``iiobs/scenarios/<name>.toml`` is used when it ships, else :func:`arm_scenario` builds
one from the model: end-effector force along the most mobile world axis at the start, a wall a
little beyond the start, gravity on and compensated, bounds estimated, gains scaled to inertia.
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .bounds import Bounds, cached_bounds
from .errors import ConfigError, IiobsError
from .estimators import KINDS, build, check_knobs
from .metrics import run_metrics
from .realism import Realism, realism_from_table, realize, resolve_friction
from .robot import Robot, load_robot
from .schema import (BOOL, OPT_STR, POS, REQUIRED, STR, VEC3, is_num, nonneg_num_or_vec,
                     num_or, num_vec_or, read_toml, section, vec_or)
from .teleop import (ConstantDelay, DelayProfile, HumanForce, JitterDelay, PDGains, RunPlan,
                     SinusoidalDelay, Teleoperator, TeleopResult, TraceDelay, Wall,
                     design_damping, require_same_nv)

SCENARIO_DIR = Path(__file__).with_name("scenarios")
FEEDBACKS = tuple(KINDS)

#: section -> key -> (default, validator, what it must be)
SCHEMA: dict[str, dict[str, tuple]] = {
    "": {"name": ("scenario", STR, "a string"), "duration": (40.0, POS, "a number > 0")},
    "robots": {
        "master": (REQUIRED, STR, "a URDF path or robot name"),
        "slave": (None, OPT_STR, "a URDF path or robot name"),
        "locked_joints": ([], lambda v: isinstance(v, list) and all(map(STR, v)), "a list of joint names"),
        "frame": (None, OPT_STR, "a frame name"),
        "chain": (None, lambda v: v is None or (isinstance(v, str) and ":" in v),
                  "'ROOT:TIP' (link or frame names)"),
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
        "integrator": ("rk4", lambda v: v in ("rk4", "semi_implicit_euler"),
                       "'rk4' or 'semi_implicit_euler'"),
        "p": (100.0, num_vec_or("inertia", "effective_inertia"),
              "a number, a list, 'inertia' or 'effective_inertia'"),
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
        "bounds": ("estimate", lambda v: v == "estimate" or isinstance(v, dict), "'estimate' or {lam1, lam2, c}"),
        "margin": (0.05, lambda v: is_num(v) and 0 <= v < 1, "a fraction in [0, 1)"),
        "budget": ("none", lambda v: v == "none" or (is_num(v) and v > 0),
                   "'none' or a number > 0 (s, for estimating the bounds)"),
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

    def with_realism(self, preset: str | None = None, seed: int | None = None) -> "Scenario":
        """The same scenario under another realism preset (its own [realism] keys still
        override the preset's values) or seed."""
        table = dict(self.realism_table)
        if seed is not None:
            table["seed"] = seed
        if preset is not None:
            table["preset"] = preset
        realism_from_table(table, self.source)  # refused here, not at the first run
        return replace(self, values=copy.deepcopy(self.values), realism_table=table,
                       knobs=copy.deepcopy(self.knobs))


def scenario_data(scenario: Scenario) -> dict:
    """The scenario as the table :func:`parse_scenario` reads (every default filled in): what
    a sweep point records, and where its axis values are set."""
    data = copy.deepcopy(scenario.values[""])
    for name, values in scenario.values.items():
        if name and not name.startswith("delay."):
            data[name] = copy.deepcopy(values)
    data["delay"] = {side: copy.deepcopy(scenario.values[f"delay.{side}"])
                     for side in ("master", "slave")}
    data["realism"] = copy.deepcopy(scenario.realism_table)
    data["knobs"] = copy.deepcopy(scenario.knobs)
    return _drop_none(data)


def _drop_none(table: dict) -> dict:
    """TOML has no null: an unset optional key is an absent key."""
    return {k: _drop_none(v) if isinstance(v, dict) else v for k, v in table.items()
            if v is not None}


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
            raise ConfigError(f"{source}: unknown section [{key}] (allowed: "
                             f"{', '.join(sorted(known | {'delay', 'knobs', 'realism'}))})")
    values = {"": section(top, SCHEMA[""], "top level", source)}
    for name in known:
        values[name] = section(sections.get(name, {}), SCHEMA[name], name, source)
    if not isinstance(delays, dict) or set(delays) - {"master", "slave"}:
        raise ConfigError(f"{source}: [delay] takes only [delay.master] and [delay.slave]")
    for side in ("master", "slave"):
        table = dict(delays.get(side, {"kind": "constant", "delay": 0.0}))
        kind = table.pop("kind", None)
        if kind not in DELAY_SCHEMA:
            raise ConfigError(f"{source}: [delay.{side}] kind must be one of "
                             f"{', '.join(DELAY_SCHEMA)}, got {kind!r}")
        values[f"delay.{side}"] = {"kind": kind, **section(table, DELAY_SCHEMA[kind],
                                                            f"delay.{side}", source)}
    realism_from_table(realism_table, source)  # bad values refused at load
    return Scenario(values, source, copy.deepcopy(realism_table), knobs)


def parse_knobs(table: dict, source: str) -> dict[str, dict[str, float]]:
    """[knobs.NAME] tables: each estimator's knobs, checked against the registry."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [knobs] must hold tables [knobs.NAME]")
    out = {}
    for name, knobs in table.items():
        if name not in KINDS:
            raise ConfigError(f"{source}: [knobs.{name}]: unknown estimator (choose from "
                             f"{', '.join(KINDS)})")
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
    return {"duration": paper["duration"], "delay": paper["delay"],
            "control": {"p": "inertia", "k_master": "eq14", "k_slave": "eq14"},
            "observer": {"bounds": "estimate"}}


# ---- resolution ---------------------------------------------------------------------------
def make_delay(spec: dict, source: str) -> DelayProfile:
    kind = spec["kind"]
    params = {k: v for k, v in spec.items() if k != "kind"}
    if kind == "constant":
        return ConstantDelay(params["delay"])
    if kind == "sinusoidal":
        return SinusoidalDelay(params["mean"], params["amplitude"], params["frequency_hz"],
                               params["phase"])
    if kind == "jitter":
        return JitterDelay(**params)
    path = Path(params["file"])
    if not path.is_absolute() and Path(source).parent.joinpath(path).is_file():
        path = Path(source).parent / path
    return TraceDelay.from_csv(path)


def _vector(value, default: np.ndarray, name: str, n: int) -> np.ndarray:
    if isinstance(value, str):
        return default.copy()
    arr = np.asarray(value, float)
    if arr.shape != (n,):
        raise ConfigError(f"{name} must have {n} entries, got {len(value)}")
    return arr


def mobility_axis(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, float]:
    """The world axis (+x, +y or +z) along which the frame is lightest at q, and its effective
    mass (kg): the largest diagonal entry of J M^-1 J^T."""
    J = robot.frame_jacobian(q)[:3]
    mobility = np.diag(J @ np.linalg.solve(robot.mass_matrix(q), J.T))
    i = int(np.argmax(mobility))
    if mobility[i] <= 0:
        raise ConfigError(f"{robot.name}: frame '{robot.frame}' cannot move at the start pose "
                         "(it lies on the axes of the joints before it): choose another with "
                         "--frame (or [robots] frame), or another start ([initial] q_master)")
    return np.eye(3)[i], 1.0 / mobility[i]


@dataclass
class Setup:
    """Everything a run needs, resolved from a scenario."""

    scenario: Scenario
    master: Robot
    slave: Robot
    bounds_master: Bounds
    bounds_slave: Bounds
    gains: PDGains
    delay_master: DelayProfile
    delay_slave: DelayProfile
    human: HumanForce | None
    wall: Wall | None
    q0_master: np.ndarray
    q0_slave: np.ndarray
    v0_master: np.ndarray
    v0_slave: np.ndarray


def _check_realism(realism: Realism, robots: dict[str, Robot], source: str) -> None:
    """Draw the plants and size the friction models once, so that a bad payload frame or a
    friction list of the wrong size is refused before anything runs."""
    if realism.is_ideal:
        return
    for role, robot in robots.items():
        try:
            realize(realism, robot, role)
            model_friction(realism, robot, f"[realism.model_friction] {role}")
        except IiobsError as exc:
            raise ConfigError(f"{source}: {exc}") from None


def model_friction(realism: Realism, robot: Robot, who: str):
    """The friction model the estimators of ``robot`` are told of (None: none)."""
    spec = realism.model_friction
    if spec is None:
        return None
    return resolve_friction(realism.friction if spec == "plant" else spec, robot, who)


def resolve(scenario: Scenario, progress: bool = False) -> Setup:
    """Load the robots, compute what is 'auto', and check the delays and gains. Estimated
    bounds come from the bounds cache when the same model was seen before; ``progress`` shows
    their search on a terminal."""
    sc, src = scenario, scenario.source
    rob = sc["robots"]
    gravity = None if rob["gravity"] else (0.0, 0.0, 0.0)

    def load(name: str) -> Robot:
        robot = load_robot(name, locked_joints=rob["locked_joints"], frame=rob["frame"],
                           gravity=gravity, chain=rob["chain"],
                           armature=rob["armature"] or None)
        robot.require_dynamics()
        return robot

    # Two loads even for one model: each plant needs its own Pinocchio data.
    master = load(rob["master"])
    slave = load(rob["slave"] or rob["master"])
    require_same_nv(master, slave)
    n = master.nv
    ini = sc["initial"]
    q0m = _vector(ini["q_master"], master.q_reference, "initial q_master", n)
    q0s = _vector(ini["q_slave"], slave.q_reference, "initial q_slave", n)
    v0m = _vector(ini["v_master"], np.zeros(n), "initial v_master", n)
    v0s = _vector(ini["v_slave"], np.zeros(n), "initial v_slave", n)
    duration = sc[""]["duration"]
    dm, ds = make_delay(sc["delay.master"], src), make_delay(sc["delay.slave"], src)
    dm.check(duration)
    ds.check(duration)

    ob = sc["observer"]
    cache: dict[str, Bounds] = {}

    def bounds_of(robot: Robot) -> Bounds:
        if isinstance(ob["bounds"], dict):
            spec = ob["bounds"]
            unknown = set(spec) - {"lam1", "lam2", "c"}
            if unknown or len(spec) != 3:
                raise ConfigError(f"{src}: [observer] bounds takes lam1, lam2, c, got {sorted(spec)}")
            return Bounds(**{k: float(v) for k, v in spec.items()})
        if robot.name not in cache:
            budget = None if ob["budget"] == "none" else ob["budget"]
            cache[robot.name] = cached_bounds(robot, margin=ob["margin"], budget=budget,
                                              progress=progress)
        return cache[robot.name]

    ctl = sc["control"]
    rule = ctl["p"] if isinstance(ctl["p"], str) else None
    p, omega_m, omega_s, km, ks = _gains(ctl, rule, master, slave, q0m, q0s, dm, ds)
    dt = 1.0 / ctl["rate_hz"]
    stiff = _damping_step(master, q0m, km, dt), _damping_step(slave, q0s, ks, dt)
    if rule == "inertia" and max(stiff) >= 1.0:
        warnings.warn(f"{src}: gains by p = 'inertia' would make the {ctl['rate_hz']:g} Hz loop "
                      f"overshoot (dt x largest eigenvalue of M^-1 K = {max(stiff):.3g}; above 1 "
                      "the held damping overshoots, above 2 it diverges): using p = "
                      "'effective_inertia'", stacklevel=2)
        p, omega_m, omega_s, km, ks = _gains(ctl, "effective_inertia", master, slave, q0m,
                                             q0s, dm, ds)
        stiff = _damping_step(master, q0m, km, dt), _damping_step(slave, q0s, ks, dt)
    if max(stiff) >= 2.0:
        raise ConfigError(
            f"{src}: the damping is too stiff for the {ctl['rate_hz']:g} Hz control loop: dt x "
            f"largest eigenvalue of M^-1 K = {max(stiff):.3g} at the start pose (must be < 2); "
            "lower [control] p or bandwidth, set k_master/k_slave, or raise rate_hz")

    def as_gain(v):
        arr = np.atleast_1d(np.asarray(v, float))
        return float(arr[0]) if arr.size == 1 else tuple(arr.tolist())

    gains = PDGains(p=as_gain(p), k_master=as_gain(km), k_slave=as_gain(ks),
                    omega_master=as_gain(omega_m), omega_slave=as_gain(omega_s),
                    alpha_master=ctl["alpha_master"], alpha_slave=ctl["alpha_slave"])

    hu = sc["human"]
    human = None
    axis = None
    if hu["enabled"]:
        axis, mass = mobility_axis(master, q0m)
        if hu["axis"] != "auto":
            axis = np.asarray(hu["axis"], float)
            axis = axis / np.linalg.norm(axis)
        amplitude = hu["amplitude"] if hu["amplitude"] != "auto" else hu["acceleration"] * mass
        offset = hu["offset"] if hu["offset"] != "auto" else amplitude / 4
        human = HumanForce(tuple(axis), amplitude, offset, hu["frequency_hz"], rob["frame"])
    wa = sc["wall"]
    wall = None
    if wa["enabled"]:
        if wa["normal"] == "human":
            if axis is None:
                raise ConfigError(f"{src}: [wall] normal = 'human' needs the human force enabled")
            normal = np.asarray(axis)
        else:
            normal = np.asarray(wa["normal"], float) / np.linalg.norm(wa["normal"])
        if wa["point"] == "auto":
            point = slave.frame_position(q0s) + wa["offset"] * normal
        else:
            point = np.asarray(wa["point"], float)
        wall = Wall(tuple(point), tuple(normal), wa["stiffness"], wa["damping"], rob["frame"])
    _check_realism(sc.realism, {"master": master, "slave": slave}, src)
    return Setup(sc, master, slave, bounds_of(master), bounds_of(slave), gains, dm, ds,
                 human, wall, q0m, q0s, v0m, v0s)


def _gains(ctl: dict, rule: str | None, master: Robot, slave: Robot, q0m, q0s, dm, ds):
    """p, omega_master, omega_slave, k_master, k_slave (Eq. 14 unless given) for a rule.

    Beyond the paper, per-joint p = bandwidth^2 * m_j, with omega_j = p_j / 2, the choice that
    makes Eq. 14 cheapest for each joint; m_j (geometric mean of both arms at the start) is
    M_jj for 'inertia', and for 'effective_inertia' 1 / (M^-1)_jj, the inertia joint j feels
    when the others move freely: on long chains M_jj is far larger (the whole arm about the
    shoulder) and its damping would outrun the control rate.
    """
    if rule is None:
        p = np.asarray(ctl["p"], float)
        omega_m, omega_s = ctl["omega_master"], ctl["omega_slave"]
    else:
        def m_of(robot: Robot, q):
            M = robot.mass_matrix(q)
            return np.diag(M) if rule == "inertia" else 1.0 / np.diag(np.linalg.inv(M))

        p = ctl["bandwidth"] ** 2 * np.sqrt(m_of(master, q0m) * m_of(slave, q0s))
        omega_m = omega_s = p / 2
    km, ks = design_damping(dm.dbar, ds.dbar, p, omega_m, omega_s, ctl["alpha_master"],
                            ctl["alpha_slave"])
    if ctl["k_master"] != "eq14":
        km = ctl["k_master"]
    if ctl["k_slave"] != "eq14":
        ks = ctl["k_slave"]
    return p, omega_m, omega_s, km, ks


def _damping_step(robot: Robot, q: np.ndarray, k, dt: float) -> float:
    """dt times the largest eigenvalue of M(q)^-1 K: the damping torque, held over a control
    period, is stable only below 2 (explicit Euler on qdd = -M^-1 K qd)."""
    k = np.broadcast_to(np.asarray(k, float), (robot.nv,))
    return float(dt * np.abs(np.linalg.eigvals(np.linalg.solve(robot.mass_matrix(q),
                                                               np.diag(k)))).max())


def observer_parameters(setup: Setup, side: str) -> dict:
    """AugmentedIIObserver's bounds and parameters for one side of a resolved scenario."""
    ob, ctl = setup.scenario["observer"], setup.scenario["control"]
    # kx's alpha k r^2 / 4 term dominates the damping's energy (Eq. 13); with per-joint k the
    # largest is the conservative scalar
    k = np.max(np.atleast_1d(setup.gains.k_master if side == "master" else setup.gains.k_slave))
    kx_max = ob["kx_max"]
    if kx_max == "none":
        kx_max = None
    elif kx_max == "rate":
        # Beyond the paper, off by default: cap kx at 1 / (control period): above it the update
        # is already the model-corrected finite difference, and the cap keeps r's growth from
        # feeding ever larger gains.
        kx_max = ctl["rate_hz"]
    return {"bounds": setup.bounds_master if side == "master" else setup.bounds_slave,
            "cr": ob["cr"], "kr": ob["kr"], "eps": ob["eps"], "alpha": ctl[f"alpha_{side}"],
            "k": float(k), "kx_max": kx_max}


def _estimator(name: str, robot: Robot, setup: Setup, side: str):
    kind = KINDS.get(name)
    if kind is None:
        raise ConfigError(f"unknown feedback '{name}' (choose from {', '.join(FEEDBACKS)})")
    sc = setup.scenario
    observer = observer_parameters(setup, side) if kind.observer else None
    est = build(name, robot, sc.knobs.get(name, {}), observer, rate_hz=sc["control"]["rate_hz"],
                friction=model_friction(sc.realism, robot, f"{side} {robot.name}"))
    if observer is None:
        return est, {}
    ob = sc["observer"]
    xh0 = _vector(ob[f"xh0_{side}"], np.zeros(robot.nv), f"observer xh0_{side}", robot.nv)
    return est, {"xh0": xh0, "r0": ob["r0"]}


@dataclass
class PreparedRun:
    """One run of a resolved scenario, built and checked, not yet run: its Teleoperator, the
    timing :meth:`Teleoperator.plan` checked, and the keyword arguments of its start."""

    setup: Setup
    feedback: str
    tele: Teleoperator
    plan: RunPlan
    initial: dict
    label: str


def prepare_run(setup: Setup, feedback: str, duration: float | None = None) -> PreparedRun:
    """The run of ``setup`` with ``feedback`` velocity (state, observer, finite_difference,
    ...), ``duration`` s (default: the scenario's); warns if its gains violate Eq. 14."""
    sc = setup.scenario
    est_m, init_m = _estimator(feedback, setup.master, setup, "master")
    est_s, init_s = _estimator(feedback, setup.slave, setup, "slave")
    tele = Teleoperator(setup.master, setup.slave, est_m, est_s, setup.gains, setup.delay_master,
                        setup.delay_slave, setup.human, setup.wall,
                        measure_interaction=sc["observer"]["measure_interaction"],
                        realism=sc.realism)
    if not tele.gain_check.satisfied:
        warnings.warn(f"{sc.name}: gains violate Eq. 14 ({tele.gain_check.describe()}); "
                      "stability is not guaranteed", stacklevel=2)
    ctl = sc["control"]
    plan = tele.plan(duration if duration is not None else sc[""]["duration"],
                     1.0 / ctl["rate_hz"], None if ctl["plant_dt"] == "auto" else ctl["plant_dt"],
                     ctl["log_every"], ctl["integrator"])
    initial = {"q0_master": setup.q0_master, "q0_slave": setup.q0_slave,
               "v0_master": setup.v0_master, "v0_slave": setup.v0_slave,
               "init_master": init_m, "init_slave": init_s}
    return PreparedRun(setup, feedback, tele, plan, initial, f"{sc.name} [{feedback}]")


#: The logs of one call of the engine stay under this many bytes: a larger group of runs is
#: split into several calls.
BATCH_LOG_BYTES = 1 << 29


def run_prepared(runs: list[PreparedRun], progress: bool = False) -> list[TeleopResult]:
    """Run ``runs``: those of one timing in shared calls of the engine (each with the result
    it gets alone). Results in the order of ``runs``."""
    from .teleop.engine import log_bytes, simulate as run_engine

    results: list[TeleopResult | None] = [None] * len(runs)
    groups: dict[RunPlan, list[int]] = {}
    for i, run in enumerate(runs):
        groups.setdefault(run.plan, []).append(i)
    for plan, members in groups.items():
        size = max(1, BATCH_LOG_BYTES // log_bytes(plan, max(runs[i].tele.nv for i in members)))
        for first in range(0, len(members), size):
            batch = members[first:first + size]
            starts = [runs[i].tele.start(**runs[i].initial) for i in batch]
            label = runs[batch[0]].label if len(batch) == 1 else f"{len(batch)} runs"
            done = run_engine([runs[i].tele for i in batch], plan, starts, progress, label)
            for i, result in zip(batch, done):
                results[i] = result
    for run, result in zip(runs, results):
        sc = run.setup.scenario
        result.info.update(scenario=sc.name, feedback=run.feedback,
                           bounds_master=run.setup.bounds_master.as_dict(),
                           bounds_slave=run.setup.bounds_slave.as_dict())
        result.metrics = run_metrics(result)
    return results


def simulate(setup: Setup, feedback: str, duration: float | None = None,
             progress: bool = False) -> TeleopResult:
    """One run of the scenario with ``feedback`` velocity (state, observer, finite_difference)."""
    return run_prepared([prepare_run(setup, feedback, duration)], progress)[0]
