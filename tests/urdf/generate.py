"""Writes the URDF corpus of tests/test_any_urdf.py: one file per situation a user meets.

Run from this folder (``python generate.py``); the files are committed, so a user can try any of
them with ``iiobs bounds FILE``. Each file's first comment says what it holds.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent


def inertial(mass=1.0, com="0 0 0.15", i=(0.01, 0.01, 0.002)) -> str:
    return (
        f'<inertial><origin xyz="{com}"/><mass value="{mass}"/>'
        f'<inertia ixx="{i[0]}" ixy="0" ixz="0" iyy="{i[1]}" iyz="0" izz="{i[2]}"/></inertial>'
    )


def link(name, body=None, visual="") -> str:
    return f'<link name="{name}">{inertial() if body is None else body}{visual}</link>'


def joint(
    name, parent, child, kind="revolute", axis="0 1 0", xyz="0 0 0.3", limit=True, extra=""
) -> str:
    lim = (
        '<limit lower="-2.5" upper="2.5" effort="100" velocity="3"/>'
        if limit is True
        else (limit or "")
    )
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{lim}{extra}</joint>'
    )


AXES = ("0 0 1", "0 1 0", "0 1 0", "1 0 0")


def chain(prefix, parent, n, first=1, scale=1.0) -> list[str]:
    parts = []
    for i in range(first, first + n):
        child = f"{prefix}link{i}"
        parts += [
            link(child, inertial(mass=round(2.0 * scale / i**0.5, 4))),
            joint(
                f"{prefix}joint{i}",
                parent,
                child,
                axis=AXES[i % 4],
                xyz=f"0 0 {0.3 * scale / i**0.3:.4f}",
            ),
        ]
        parent = child
    return parts


def tool(parent, z=0.2) -> list[str]:
    return [
        '<link name="tool"/>',
        joint("tool_joint", parent, "tool", kind="fixed", xyz=f"0.05 0 {z}", limit=None),
    ]


def robot(name, parts, note) -> str:
    body = "\n  ".join(parts)
    return f'<?xml version="1.0"?>\n<!-- {note} -->\n<robot name="{name}">\n  {body}\n</robot>\n'


CORPUS = {
    "duplicate_frame_names": (
        [
            '<link name="base"/>',
            *chain("", "base", 3),
            link("right_hand", inertial(0.2)),
            joint("right_hand", "link3", "right_hand", kind="fixed", limit=None),
        ],
        "a link and a fixed joint share the name right_hand (as in Baxter's URDF)",
    ),
    "two_arm_tree": (
        ['<link name="torso"/>', *chain("left_", "torso", 3), *chain("right_", "torso", 3)],
        "a torso with two 3-joint arms: a tree, not a chain",
    ),
    "tree_30_joints": (
        [
            '<link name="pelvis"/>',
            *chain("leg_l_", "pelvis", 6),
            *chain("leg_r_", "pelvis", 6),
            *chain("torso_", "pelvis", 2),
            *chain("arm_l_", "torso_link2", 7, scale=0.6),
            *chain("arm_r_", "torso_link2", 7, scale=0.6),
            *chain("head_", "torso_link2", 2, scale=0.3),
        ],
        "a humanoid's 30 joints without a floating joint: loads as one fixed-base tree",
    ),
    "gripper_mimic": (
        [
            '<link name="base"/>',
            *chain("", "base", 2),
            link("finger_left", inertial(0.05, "0 0 0.02", (1e-5, 1e-5, 1e-5))),
            link("finger_right", inertial(0.05, "0 0 0.02", (1e-5, 1e-5, 1e-5))),
            joint(
                "finger_left_joint",
                "link2",
                "finger_left",
                kind="prismatic",
                axis="1 0 0",
                xyz="0 0.02 0.1",
                limit='<limit lower="0" upper="0.04" effort="20" velocity="0.2"/>',
            ),
            joint(
                "finger_right_joint",
                "link2",
                "finger_right",
                kind="prismatic",
                axis="-1 0 0",
                xyz="0 -0.02 0.1",
                limit='<limit lower="0" upper="0.04" effort="20" velocity="0.2"/>',
                extra='<mimic joint="finger_left_joint" multiplier="1" offset="0"/>',
            ),
        ],
        "a 2-joint arm with a parallel gripper whose right finger mimics the left",
    ),
    "point_mass_wrist": (
        [
            '<link name="base"/>',
            *chain("", "base", 2),
            link("wrist", inertial(0.5, "0 0 0", (0, 0, 0))),
            joint("wrist_roll", "link2", "wrist", axis="0 0 1", xyz="0 0 0.25"),
        ],
        "the last joint turns a point mass on its own axis: M(q) singular without rotor inertia",
    ),
    "kinematic_only": (
        [
            '<link name="base"/>',
            '<link name="l1"/>',
            '<link name="l2"/>',
            '<link name="l3"/>',
            joint("j1", "base", "l1", axis="0 0 1"),
            joint("j2", "l1", "l2"),
            joint("j3", "l2", "l3"),
        ],
        "an industrial arm's kinematic description: no <inertial> anywhere",
    ),
    "floating_base": (
        [
            '<link name="world_link"/>',
            link("base", inertial(5.0)),
            joint("root", "world_link", "base", kind="floating", limit=None),
            *chain("", "base", 3),
        ],
        "a mobile base on a floating joint, with a 3-joint arm",
    ),
    "prismatic": (
        [
            '<link name="base"/>',
            link("carriage", inertial(3.0)),
            joint(
                "rail",
                "base",
                "carriage",
                kind="prismatic",
                axis="1 0 0",
                xyz="0 0 0.1",
                limit='<limit lower="-0.5" upper="0.5" effort="200" velocity="1"/>',
            ),
            *chain("", "carriage", 2),
        ],
        "a 2-joint arm on a linear rail (prismatic joint, m)",
    ),
    "continuous": (
        [
            '<link name="base"/>',
            *chain("", "base", 2),
            link("turret", inertial(0.8)),
            joint("spin", "link2", "turret", kind="continuous", axis="0 0 1", limit=None),
        ],
        "a continuous (unlimited, wrapping) joint at the wrist",
    ),
    "no_limits": (
        [
            '<link name="base"/>',
            link("l1"),
            link("l2"),
            joint("j1", "base", "l1", axis="0 0 1", limit=None),
            joint("j2", "l1", "l2", limit='<limit effort="50" velocity="2"/>'),
            *tool("l2"),
        ],
        "revolute joints without position limits (no <limit> at all, or no lower/upper)",
    ),
    "non_unit_axis": (
        [
            '<link name="base"/>',
            link("l1"),
            link("l2"),
            joint("j1", "base", "l1", axis="0 0 2"),
            joint("j2", "l1", "l2", axis="0 3 4"),
            *tool("l2"),
        ],
        "joint axes that are not unit vectors (0 0 2, 0 3 4)",
    ),
    "zero_mass_leaf": (
        [
            '<link name="base"/>',
            *chain("", "base", 2),
            link("sensor", inertial(0.0, "0 0 0", (0, 0, 0))),
            joint("sensor_tilt", "link2", "sensor", xyz="0 0 0.2"),
        ],
        "the last joint moves only a zero-mass link (a sensor mount)",
    ),
    "link_without_inertial": (
        [
            '<link name="base"/>',
            link("l1"),
            '<link name="adapter"/>',
            link("l2"),
            joint("j1", "base", "l1", axis="0 0 1"),
            joint("j2", "l1", "adapter"),
            joint("j3", "adapter", "l2", axis="1 0 0", xyz="0 0 0.05"),
        ],
        "a middle link without <inertial>: the links after it still give M(q) full rank",
    ),
    "missing_meshes": (
        [
            '<link name="base"><visual><geometry><mesh filename="package://nowhere/base.stl"/>'
            "</geometry></visual></link>",
            link(
                "l1",
                visual='<visual><geometry><mesh filename="meshes/l1.dae"/></geometry></visual>',
            ),
            link(
                "l2",
                visual='<collision><geometry><mesh filename="/no/such/l2.stl"/></geometry>'
                "</collision>",
            ),
            joint("j1", "base", "l1", axis="0 0 1"),
            joint("j2", "l1", "l2"),
            *tool("l2"),
        ],
        "visual and collision meshes that do not exist (dynamics never need them)",
    ),
    "two_roots": (
        [
            '<link name="base"/>',
            *chain("", "base", 2),
            '<link name="table"/>',
            link("lamp"),
            joint("lamp_joint", "table", "lamp"),
        ],
        "two trees in one file: base (an arm) and table (a lamp), not joined",
    ),
    "long_chain_50": (
        ['<link name="base"/>', *chain("", "base", 50, scale=0.4)],
        "a serial chain of 50 revolute joints",
    ),
    "missing_link": (
        [
            '<link name="base"/>',
            link("l1"),
            joint("j1", "base", "l1"),
            joint("j2", "l1", "l2_typo"),
        ],
        "joint j2's child link l2_typo is not defined",
    ),
    "unknown_joint_type": (
        ['<link name="base"/>', link("l1"), joint("j1", "base", "l1", kind="spherical")],
        "a joint of type spherical, which URDF does not have",
    ),
    "inverted_limits": (
        [
            '<link name="base"/>',
            link("l1"),
            link("l2"),
            joint("j1", "base", "l1"),
            joint(
                "j2", "l1", "l2", limit='<limit lower="1.0" upper="-1.0" effort="50" velocity="2"/>'
            ),
        ],
        "joint j2's lower limit is above its upper limit",
    ),
    "negative_mass": (
        [
            '<link name="base"/>',
            link("l1"),
            link("l2", inertial(-1.0)),
            joint("j1", "base", "l1"),
            joint("j2", "l1", "l2"),
        ],
        "link l2 has a negative mass",
    ),
}

EXTRA = {
    "xml_error": '<?xml version="1.0"?>\n<!-- malformed XML: an unclosed element -->\n'
    '<robot name="broken">\n  <link name="base">\n</robot>\n',
    "empty": "",
    "not_urdf": '<?xml version="1.0"?>\n<!-- an SDF file saved as .urdf -->\n'
    '<sdf version="1.6"><model name="m"/></sdf>\n',
}


def main() -> None:
    for name, (parts, note) in CORPUS.items():
        (HERE / f"{name}.urdf").write_text(robot(name, parts, note))
    for name, text in EXTRA.items():
        (HERE / f"{name}.urdf").write_text(text)


if __name__ == "__main__":
    main()
