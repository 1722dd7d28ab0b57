"""What a real arm adds to the ideal simulation, as parameters: sensors, plant against model,
friction, lossy channels; the ``ideal``, ``typical`` and ``harsh`` presets; the TOML section.

Every number of the presets and where it comes from is in ``docs/realism.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from ..errors import ConfigError, IiobsError
from ..schema import is_num

PRESET_NAMES = ("ideal", "typical", "harsh")

#: Control ticks per block of random numbers: sensors and channels draw a block at a time, the
#: engine one per chunk of this many control steps, so that a run's draws do not depend on
#: its length or on how it is driven.
BLOCK = 2000

#: Random streams of a seed: one per perturbed plant, sensor and channel, so that each draw
#: is the same whatever else is switched on.
_STREAMS = {
    "plant_master": 0,
    "plant_slave": 1,
    "sensor_master": 2,
    "sensor_slave": 3,
    "channel_master": 4,
    "channel_slave": 5,
}


def stream(seed: int, name: str) -> np.random.Generator:
    """The random generator of stream ``name`` (e.g. ``sensor_master``) for ``seed``."""
    return np.random.default_rng([seed, _STREAMS[name]])


def _rules_check(obj, rules: dict[str, tuple]) -> None:
    for name, (ok, what) in rules.items():
        value = getattr(obj, name)
        if not ok(value):
            raise ConfigError(f"{obj.LABEL} {name} = {value!r} must be {what}")


_NONNEG = (lambda v: is_num(v) and v >= 0, "a number >= 0")
_PROB = (lambda v: is_num(v) and 0 <= v < 1, "a probability in [0, 1)")
_FRACTION = (lambda v: is_num(v) and 0 <= v < 1, "a fraction in [0, 1)")
_COEFF = (
    lambda v: (
        (is_num(v) and v >= 0)
        or (isinstance(v, (list, tuple)) and len(v) > 0 and all(is_num(x) and x >= 0 for x in v))
    ),
    "a number >= 0 or a list of them (one per joint)",
)


@dataclass(frozen=True)
class SensorSpec:
    """What an estimator and a controller receive of one arm, against the truth.

    Positions: ``y = Q(q(t + delta) + n)``, n white (``position_noise`` std, rad), Q rounding to
    ``position_step`` (rad; or 2 pi / ``counts_per_rev``; 0: exact), delta the sample instant's
    jitter (``timing_jitter`` std, s). ``timestamps``: the estimator is told the ``nominal``
    period or the ``measured`` interval between sample instants. A sample repeats the previous
    reading exactly with ``stale_probability``, and is missing (no estimator step) with
    ``drop_probability``. Torque: ``u_meas = (1 + s_j) u + b_j + n``, s_j and b_j drawn once per
    joint, uniformly within +-``torque_scale_error`` and +-``torque_bias`` (N m), n white
    (``torque_noise`` std, N m).
    """

    LABEL = "[realism.sensor]"
    position_step: float = 0.0
    counts_per_rev: float = 0.0
    position_noise: float = 0.0
    torque_scale_error: float = 0.0
    torque_bias: float = 0.0
    torque_noise: float = 0.0
    timing_jitter: float = 0.0
    timestamps: str = "nominal"
    stale_probability: float = 0.0
    drop_probability: float = 0.0

    def __post_init__(self) -> None:
        _rules_check(
            self,
            {
                "position_step": _NONNEG,
                "counts_per_rev": _NONNEG,
                "position_noise": _NONNEG,
                "torque_scale_error": _FRACTION,
                "torque_bias": _NONNEG,
                "torque_noise": _NONNEG,
                "timing_jitter": _NONNEG,
                "timestamps": (lambda v: v in ("nominal", "measured"), "'nominal' or 'measured'"),
                "stale_probability": _PROB,
                "drop_probability": _PROB,
            },
        )
        if self.position_step > 0 and self.counts_per_rev > 0:
            raise ConfigError(f"{self.LABEL} give position_step or counts_per_rev, not both")
        if self.stale_probability + self.drop_probability >= 1:
            raise ConfigError(f"{self.LABEL} stale_probability + drop_probability must be < 1")

    @property
    def step(self) -> float:
        """The quantization step (rad), 0 for exact readings."""
        return 2 * math.pi / self.counts_per_rev if self.counts_per_rev > 0 else self.position_step

    @property
    def is_ideal(self) -> bool:
        return self == SensorSpec()


@dataclass(frozen=True)
class FrictionSpec:
    """Joint friction as parameters (see :mod:`iiobs.friction`). ``scale = "absolute"``: viscous
    in N m s/rad, coulomb and stiction in N m; ``scale = "inertia"``: the same numbers times each
    joint's M_jj at the reference configuration (so viscous in 1/s and coulomb in rad/s^2), which
    sizes one preset for any arm."""

    LABEL = "[realism.friction]"
    scale: str = "absolute"
    viscous: Any = 0.0
    coulomb: Any = 0.0
    stiction: Any = 0.0
    stribeck_velocity: float = 0.1
    smoothing_velocity: float = 0.05

    def __post_init__(self) -> None:
        _rules_check(
            self,
            {
                "scale": (lambda v: v in ("absolute", "inertia"), "'absolute' or 'inertia'"),
                "viscous": _COEFF,
                "coulomb": _COEFF,
                "stiction": _COEFF,
                "stribeck_velocity": (lambda v: is_num(v) and v > 0, "a number > 0 (rad/s)"),
                "smoothing_velocity": (lambda v: is_num(v) and v > 0, "a number > 0 (rad/s)"),
            },
        )

    @property
    def is_zero(self) -> bool:
        return all(
            not any(c) if isinstance(c, (list, tuple)) else c == 0
            for c in (self.viscous, self.coulomb, self.stiction)
        )


@dataclass(frozen=True)
class PlantSpec:
    """The simulated plant against the model the estimators and controllers use: each moving
    link's mass and rotational inertia (about its centre of mass) scaled by factors drawn in
    [1 - inertia_error, 1 + inertia_error]; a payload (``payload_mass`` kg, or
    ``payload_fraction`` of the arm's mass) with its centre of mass at ``payload_com`` (m) in
    ``payload_frame`` (default: the interaction frame)."""

    LABEL = "[realism.plant]"
    inertia_error: float = 0.0
    payload_mass: float = 0.0
    payload_fraction: float = 0.0
    payload_com: tuple = (0.0, 0.0, 0.0)
    payload_frame: str | None = None

    def __post_init__(self) -> None:
        _rules_check(
            self,
            {
                "inertia_error": _FRACTION,
                "payload_mass": _NONNEG,
                "payload_fraction": _NONNEG,
                "payload_com": (
                    lambda v: (
                        isinstance(v, (list, tuple)) and len(v) == 3 and all(is_num(x) for x in v)
                    ),
                    "a 3-vector (m)",
                ),
                "payload_frame": (lambda v: v is None or isinstance(v, str), "a frame name"),
            },
        )
        object.__setattr__(self, "payload_com", tuple(float(x) for x in self.payload_com))
        if self.payload_mass > 0 and self.payload_fraction > 0:
            raise ConfigError(f"{self.LABEL} give payload_mass or payload_fraction, not both")

    @property
    def is_ideal(self) -> bool:
        return self.inertia_error == 0 and self.payload_mass == 0 and self.payload_fraction == 0


@dataclass(frozen=True)
class ChannelSpec:
    """Packet loss on each delay channel (a ``loss`` fraction of the packets, in bursts of
    ``burst`` packets on average: Gilbert-Elliott; ``burst = 1``: independent losses) and a
    per-packet extra delay uniform in [0, ``jitter``] s, which reorders packets. The receiver
    holds the newest packet it has."""

    LABEL = "[realism.channel]"
    loss: float = 0.0
    burst: float = 1.0
    jitter: float = 0.0

    def __post_init__(self) -> None:
        _rules_check(
            self,
            {
                "loss": _PROB,
                "jitter": _NONNEG,
                "burst": (lambda v: is_num(v) and v >= 1, "a number >= 1 (packets)"),
            },
        )
        if self.burst > 1 and self.loss / (1 - self.loss) > self.burst:
            raise ConfigError(
                f"{self.LABEL} loss {self.loss} needs bursts of at least "
                f"{self.loss / (1 - self.loss):.3g} packets, got {self.burst}"
            )

    @property
    def is_ideal(self) -> bool:
        return self.loss == 0 and self.jitter == 0


@dataclass(frozen=True)
class Realism:
    """All of it, for both arms (each arm gets its own random draws from ``seed``).
    ``model_friction``: the friction the estimators are told of: None, ``"plant"`` (the plant's
    own, exactly) or a :class:`FrictionSpec`."""

    preset: str = "ideal"
    seed: int = 0
    sensor: SensorSpec = field(default_factory=SensorSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    friction: FrictionSpec = field(default_factory=FrictionSpec)
    model_friction: FrictionSpec | str | None = None
    channel: ChannelSpec = field(default_factory=ChannelSpec)

    def __post_init__(self) -> None:
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0):
            raise ConfigError(f"[realism] seed must be an integer >= 0, got {self.seed!r}")
        if not (
            self.model_friction is None
            or self.model_friction == "plant"
            or isinstance(self.model_friction, FrictionSpec)
        ):
            raise ConfigError(
                "[realism] model_friction must be 'none', 'plant' or a friction "
                f"table, got {self.model_friction!r}"
            )

    @property
    def is_ideal(self) -> bool:
        return (
            self.sensor.is_ideal
            and self.plant.is_ideal
            and self.friction.is_zero
            and self.channel.is_ideal
            and self.model_friction is None
        )

    def as_dict(self) -> dict:
        out = asdict(self)
        if isinstance(self.model_friction, str):
            out["model_friction"] = self.model_friction
        return out


#: The presets as TOML-like tables (section -> key -> value); sources in docs/realism.md.
PRESETS: dict[str, dict[str, dict]] = {
    "ideal": {},
    "typical": {
        "sensor": {
            "counts_per_rev": 2.0**18,
            "torque_scale_error": 0.02,
            "torque_noise": 0.05,
            "timing_jitter": 2e-5,
        },
        "plant": {"inertia_error": 0.10, "payload_fraction": 0.05, "payload_com": [0.0, 0.0, 0.05]},
        "friction": {
            "scale": "inertia",
            "viscous": 0.2,
            "coulomb": 0.2,
            "smoothing_velocity": 0.05,
        },
        "channel": {"loss": 0.01, "burst": 3.0, "jitter": 5e-4},
    },
    "harsh": {
        "sensor": {
            "position_noise": 1e-4,
            "torque_scale_error": 0.05,
            "torque_bias": 0.2,
            "torque_noise": 0.1,
            "timing_jitter": 1.3e-4,
            "timestamps": "measured",
            "stale_probability": 0.06,
            "drop_probability": 0.001,
        },
        "plant": {"inertia_error": 0.30, "payload_fraction": 0.05, "payload_com": [0.0, 0.0, 0.05]},
        "friction": {
            "scale": "inertia",
            "viscous": 0.5,
            "coulomb": 0.5,
            "stiction": 0.3,
            "stribeck_velocity": 0.1,
            "smoothing_velocity": 0.05,
        },
        "channel": {"loss": 0.05, "burst": 5.0, "jitter": 2e-3},
    },
}

_SECTIONS = {
    "sensor": SensorSpec,
    "plant": PlantSpec,
    "friction": FrictionSpec,
    "channel": ChannelSpec,
}


def _build(cls, table: dict, where: str, source: str):
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{unknown[0]}' in [{where}] (allowed: {', '.join(names)})"
        )
    try:
        return cls(**table)
    except IiobsError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def realism_from_table(table: dict | None, source: str = "realism") -> Realism:
    """A [realism] table (as read from TOML): its ``preset`` (default ideal) gives the starting
    values, and each section's keys override them."""
    table = dict(table or {})
    preset = table.pop("preset", "ideal")
    if preset not in PRESETS:
        raise ConfigError(
            f"{source}: unknown realism preset '{preset}' (choose from {', '.join(PRESET_NAMES)})"
        )
    base = PRESETS[preset]
    allowed = {"seed", "model_friction", *_SECTIONS}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{unknown[0]}' in [realism] "
            f"(allowed: preset, {', '.join(sorted(allowed))})"
        )
    parts = {}
    for name, cls in _SECTIONS.items():
        given = table.get(name, {})
        if not isinstance(given, dict):
            raise ConfigError(f"{source}: [realism.{name}] must be a table")
        parts[name] = _build(cls, {**base.get(name, {}), **given}, f"realism.{name}", source)
    mf = table.get("model_friction", "none")
    if isinstance(mf, dict):
        mf = _build(FrictionSpec, mf, "realism.model_friction", source)
    elif mf == "none":
        mf = None
    elif mf != "plant":
        raise ConfigError(
            f"{source}: [realism] model_friction = {mf!r} must be 'none', 'plant' "
            "or a friction table"
        )
    seed = table.get("seed", 0)
    try:
        return Realism(preset=preset, seed=seed, model_friction=mf, **parts)
    except IiobsError as exc:
        raise ConfigError(f"{source}: {exc}") from None
