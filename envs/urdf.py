"""Generates the project's own UR5 + suction-cup URDF from the standard DH table.

URDF joints rotate *after* their fixed origin, DH joints *before* their fixed part, so URDF link ``link_i``
is DH frame ``i-1`` rotated by ``q_i``, and joint ``i+1``'s origin is DH row ``i``'s fixed part
``Tz(d_i) Tx(a_i) Rx(alpha_i)``. The flange link is DH frame 6 exactly; the cup tip lies on its z-axis.
Geometry is primitive cylinders sized like the real arm (collision shapes are the same as the visuals).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .kinematics import (
    N_JOINTS,
    UR5_A,
    UR5_ALPHA,
    UR5_BASE_MASS,
    UR5_D,
    UR5_JOINT_LIMIT,
    UR5_LINK_MASSES,
    UR5_MAX_SPEED,
    UR5_MAX_TORQUE,
)

# Shapes of each link in its own URDF frame (z = the link's joint axis), after the real UR5's outline:
# (radius, length, centre, along) with 'z' along the joint axis and 'x' along the DH link length a_i.
# The upper arm and forearm sit at the real arm's offsets along the parallel joint axes (0.13585 m and
# 0.01615 m; ur_description), which the DH table folds into d4; this keeps them clear of the base.
LINK_SHAPES = (
    ((0.06, 0.069, (0, 0, 0.0545), "z"),),  # shoulder column, from the base's top to joint 2
    ((0.06, 0.2, (0, 0, 0.068), "z"), (0.045, 0.425, (-0.2125, 0, 0.13585), "x")),  # shoulder housing, upper arm
    ((0.05, 0.16, (0, 0, 0.076), "z"), (0.035, 0.39225, (-0.196125, 0, 0.01615), "x")),  # elbow housing, forearm
    ((0.04, 0.11, (0, 0, 0.0625), "z"),),  # wrist 1
    ((0.04, 0.09, (0, 0, 0.045), "z"),),  # wrist 2
    ((0.04, 0.0823, (0, 0, 0.04115), "z"),),  # wrist 3, up to the flange
)
BASE_RADIUS, BASE_HEIGHT = 0.075, 0.02

# Link indices as PyBullet numbers them (joint j's child link has index j; the base is -1).
FLANGE_LINK = N_JOINTS
TIP_LINK = N_JOINTS + 1

GREY, BLUE, BLACK = "0.75 0.75 0.78 1", "0.25 0.45 0.75 1", "0.1 0.1 0.1 1"
_MATERIAL_NAMES = {GREY: "grey", BLUE: "blue", BLACK: "black"}


@dataclass(frozen=True)
class _Cylinder:
    radius: float
    length: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    rgba: str


def _fmt(values) -> str:
    return " ".join(f"{v:.17g}" for v in values)


def _link_cylinders(i: int) -> list[_Cylinder]:
    """Primitive shapes of URDF link ``link_{i+1}`` in its own frame."""
    shapes = []
    for radius, length, centre, along in LINK_SHAPES[i]:
        rpy, rgba = ((0, 0, 0), BLUE) if along == "z" else ((0, np.pi / 2, 0), GREY)
        shapes.append(_Cylinder(radius, length, centre, rpy, rgba))
    return shapes


def _inertial(mass: float, xyz, radius: float, length: float) -> str:
    """Solid-cylinder inertia about its centre (axis z); good enough for position-controlled motors."""
    ixx = mass * (3 * radius**2 + length**2) / 12
    izz = mass * radius**2 / 2
    return (
        f'<inertial><origin xyz="{_fmt(xyz)}" rpy="0 0 0"/><mass value="{mass:.17g}"/>'
        f'<inertia ixx="{ixx:.17g}" iyy="{ixx:.17g}" izz="{izz:.17g}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _geometry_xml(shapes: list[_Cylinder]) -> str:
    parts = []
    for s in shapes:
        origin = f'<origin xyz="{_fmt(s.xyz)}" rpy="{_fmt(s.rpy)}"/>'
        geom = f'<geometry><cylinder radius="{s.radius:.17g}" length="{s.length:.17g}"/></geometry>'
        parts.append(
            f'<visual>{origin}{geom}<material name="{_MATERIAL_NAMES[s.rgba]}"><color rgba="{s.rgba}"/></material></visual>'
        )
        parts.append(f"<collision>{origin}{geom}</collision>")
    return "".join(parts)


def _link_xml(name: str, shapes: list[_Cylinder], inertial: str) -> str:
    return f"<link name={quoteattr(name)}>{inertial}{_geometry_xml(shapes)}</link>"


def ur5_suction_urdf(cup_length_m: float = 0.05, cup_radius_m: float = 0.015) -> str:
    """URDF text of the UR5 with a suction cup of the given length and radius on its flange."""
    links = [
        _link_xml(
            "base_link",
            [_Cylinder(BASE_RADIUS, BASE_HEIGHT, (0, 0, BASE_HEIGHT / 2), (0, 0, 0), GREY)],
            _inertial(UR5_BASE_MASS, (0, 0, BASE_HEIGHT / 2), BASE_RADIUS, BASE_HEIGHT),
        )
    ]
    joints = []
    parent_origin = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for i in range(N_JOINTS):
        name = f"link_{i + 1}"
        d, a = UR5_D[i], UR5_A[i]
        radius, length, centre, _ = LINK_SHAPES[i][-1]
        links.append(_link_xml(name, _link_cylinders(i), _inertial(UR5_LINK_MASSES[i], centre, radius, length)))
        parent = "base_link" if i == 0 else f"link_{i}"
        xyz, rpy = parent_origin
        joints.append(
            f'<joint name="joint_{i + 1}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
            f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/><axis xyz="0 0 1"/>'
            f'<limit lower="{-UR5_JOINT_LIMIT:.17g}" upper="{UR5_JOINT_LIMIT:.17g}" effort="{UR5_MAX_TORQUE[i]:.17g}" '
            f'velocity="{UR5_MAX_SPEED:.17g}"/>'
            f'<dynamics damping="0.0" friction="0.0"/></joint>'
        )
        parent_origin = ((a, 0.0, d), (UR5_ALPHA[i], 0.0, 0.0))
    cup = [_Cylinder(cup_radius_m, cup_length_m, (0, 0, cup_length_m / 2), (0, 0, 0), BLACK)]
    links.append(_link_xml("flange", cup, _inertial(0.05, (0, 0, cup_length_m / 2), cup_radius_m, cup_length_m)))
    links.append(_link_xml("cup_tip", [], _inertial(1e-4, (0, 0, 0), 0.001, 0.001)))
    xyz, rpy = parent_origin
    joints.append(
        '<joint name="flange_joint" type="fixed"><parent link="link_6"/><child link="flange"/><origin '
        f'xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/></joint>'
    )
    joints.append(
        '<joint name="cup_tip_joint" type="fixed"><parent link="flange"/><child link="cup_tip"/><origin xyz="0 0 '
        f'{cup_length_m:.17g}" rpy="0 0 0"/></joint>'
    )
    return '<?xml version="1.0"?>\n<robot name="ur5_suction">\n' + "\n".join(links + joints) + "\n</robot>\n"


def write_urdf(path: str | Path, cup_length_m: float = 0.05, cup_radius_m: float = 0.015) -> Path:
    """Writes the URDF to ``path`` and returns it (for users who want the file itself)."""
    path = Path(path)
    path.write_text(ur5_suction_urdf(cup_length_m, cup_radius_m))
    return path


if __name__ == "__main__":
    import sys

    print(write_urdf(sys.argv[1] if len(sys.argv) > 1 else "ur5_suction.urdf"))
