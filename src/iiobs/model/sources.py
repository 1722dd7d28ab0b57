"""Where a robot comes from: a URDF path, a URDF shipped with iiobs, or an example-robot-data
name (with its SRDF's reference posture and rotor parameters), and the Pinocchio model built from
it without geometry (meshes are never needed for the dynamics)."""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .urdf import UrdfText, build_model, read_urdf

#: URDF files shipped with iiobs (the paper's arm, generated chains), by stem name.
BUNDLED_ROBOTS_DIR = Path(__file__).parents[1] / "robots"


@dataclass(frozen=True)
class Source:
    """Where a robot comes from: its URDF, and what example-robot-data adds to it."""

    name: str
    urdf: Path
    srdf: Path | None = None
    ref_posture: str | None = None
    rotor_parameters: bool = False
    #: How errors name this robot: its path, or its name when it comes from a package.
    label: str = ""


def bundled_robot_names() -> list[str]:
    """Names of the URDF files in iiobs's ``iiobs/robots/`` folder."""
    if not BUNDLED_ROBOTS_DIR.is_dir():
        return []
    return sorted(p.stem for p in BUNDLED_ROBOTS_DIR.glob("*.urdf"))


def erd_loaders() -> dict:
    from example_robot_data import robots_loader

    loaders = dict(robots_loader.ROBOTS)
    # example-robot-data 5.0 maps "ur3" to the UR5 loader; the UR3 loader is the right one.
    loaders["ur3"] = robots_loader.UR3Loader
    return loaders


def erd_source(name: str, loader) -> Source:
    from example_robot_data.utils import getModelPath

    if not loader.urdf_filename:
        raise ModelError(f"example-robot-data robot '{name}' has no URDF (only SDF)")
    rel = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    root = Path(getModelPath(rel))
    if getattr(loader, "free_flyer", False):
        raise ModelError(
            f"example-robot-data robot '{name}' has a floating base (its loader adds a "
            f"free-flyer root joint); iiobs needs a fixed base: give its URDF file "
            f"({(root / rel).resolve()}) to have its root link bolted to the world, with "
            "--chain ROOT:TIP to keep one arm"
        )
    srdf = None
    if loader.srdf_filename:
        srdf = root / loader.path / loader.srdf_subpath / loader.srdf_filename
    return Source(
        name=name,
        urdf=root / rel,
        srdf=srdf,
        ref_posture=loader.ref_posture if srdf is not None else None,
        rotor_parameters=bool(getattr(loader, "has_rotor_parameters", False)),
        label=f"example-robot-data '{name}'",
    )


def resolve_source(source: str | os.PathLike) -> Source:
    text = os.fspath(source)
    path = Path(text).expanduser()
    if path.is_file():
        return Source(name=path.stem, urdf=path, label=str(path))
    looks_like_path = path.suffix.lower() in (".urdf", ".xml") or os.sep in text
    if looks_like_path:
        raise ModelError(f"{text}: no such URDF file")
    if text in bundled_robot_names():
        return Source(name=text, urdf=BUNDLED_ROBOTS_DIR / f"{text}.urdf", label=text)
    loaders = erd_loaders()
    if text in loaders:
        return erd_source(text, loaders[text])
    known = bundled_robot_names() + sorted(loaders)
    close = difflib.get_close_matches(text, known, n=5, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise ModelError(
        f"unknown robot '{text}': not a URDF file, not a bundled robot "
        f"({', '.join(bundled_robot_names())}) and not an example-robot-data name{hint}"
    )


def build_model_of(src: Source) -> tuple[pin.Model, np.ndarray, UrdfText]:
    """The kinematic-dynamic model (no geometry: meshes are not needed) and its reference q."""
    urdf = read_urdf(src.urdf)
    model = build_model(urdf)
    q_ref = pin.neutral(model)
    if src.srdf is not None and src.srdf.is_file():
        if src.rotor_parameters:
            pin.loadRotorParameters(model, str(src.srdf), False)
            model.armature = np.multiply(
                model.rotorInertia.flat, np.square(model.rotorGearRatio.flat)
            )
        pin.loadReferenceConfigurations(model, str(src.srdf), False)
        if src.ref_posture is not None and src.ref_posture in model.referenceConfigurations:
            q_ref = pin.normalize(model, model.referenceConfigurations[src.ref_posture].copy())
    return model, q_ref, urdf
