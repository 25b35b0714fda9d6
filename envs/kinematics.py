"""UR5 kinematics in numpy: the standard DH table, batched forward kinematics,
the geometric Jacobian and damped-least-squares IK.

Conventions follow Universal Robots' published standard DH parameters, so a
joint vector ``q`` (radians) means the same pose here as on the real robot and
in any standard-DH toolbox: ``T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
All functions accept any leading batch shape ``[..., 6]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

N_JOINTS = 6

# Universal Robots, "DH parameters for calculations of kinematics and dynamics" (UR5, CB-series).
UR5_D = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
UR5_A = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
UR5_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
# Manufacturer's link masses (kg) for links 1..6 and the joint limits (+-360 deg on every joint).
UR5_LINK_MASSES = np.array([3.7, 8.393, 2.275, 1.219, 1.219, 0.1879])
UR5_BASE_MASS = 4.0
UR5_JOINT_LIMIT = 2.0 * np.pi
# Rated joint torques (N m) and maximum joint speed (rad/s) from the UR5 data sheet.
UR5_MAX_TORQUE = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
UR5_MAX_SPEED = np.pi

DOWN = np.array([0.0, 0.0, -1.0])


class Poses(NamedTuple):
    """Homogeneous transforms ``[..., 4, 4]`` of the tool flange and the suction-cup tip in the base frame."""

    flange: np.ndarray
    tip: np.ndarray


def _dh_transforms(q: np.ndarray) -> np.ndarray:
    """Per-joint DH transforms ``[..., 6, 4, 4]`` for joint vectors ``[..., 6]``."""
    ct, st = np.cos(q), np.sin(q)
    ca, sa = np.cos(UR5_ALPHA), np.sin(UR5_ALPHA)
    t = np.zeros(q.shape + (4, 4))
    t[..., 0, 0], t[..., 0, 1], t[..., 0, 2], t[..., 0, 3] = ct, -st * ca, st * sa, UR5_A * ct
    t[..., 1, 0], t[..., 1, 1], t[..., 1, 2], t[..., 1, 3] = st, ct * ca, -ct * sa, UR5_A * st
    t[..., 2, 1], t[..., 2, 2], t[..., 2, 3] = sa, ca, UR5_D
    t[..., 3, 3] = 1.0
    return t


def _as_joint_array(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (N_JOINTS,):
        raise ValueError(f"joint vectors must have a last axis of {N_JOINTS}, got shape {q.shape}")
    return q


def joint_frames(q: np.ndarray) -> np.ndarray:
    """Base-frame transforms of DH frames 0..6 ``[..., 7, 4, 4]`` (frame 0 is the base, 6 the flange)."""
    q = _as_joint_array(q)
    local = _dh_transforms(q)
    frames = np.empty(q.shape[:-1] + (N_JOINTS + 1, 4, 4))
    frames[..., 0, :, :] = np.eye(4)
    for i in range(N_JOINTS):
        frames[..., i + 1, :, :] = frames[..., i, :, :] @ local[..., i, :, :]
    return frames


def forward_kinematics(q: np.ndarray, cup_length_m: float = 0.05) -> Poses:
    """Flange and cup-tip poses for joint vectors of any batch shape ``[..., 6]``.

    The suction cup points along the flange's z-axis; its tip lies ``cup_length_m`` beyond the flange.
    """
    flange = joint_frames(q)[..., -1, :, :]
    tip = flange.copy()
    tip[..., :3, 3] += cup_length_m * flange[..., :3, 2]
    return Poses(flange=flange, tip=tip)


def tip_jacobian(q: np.ndarray, cup_length_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Geometric Jacobian ``[..., 6, 6]`` (rows: linear velocity, then angular) of the cup tip, and the tip pose."""
    frames = joint_frames(q)
    flange = frames[..., -1, :, :]
    p_tip = flange[..., :3, 3] + cup_length_m * flange[..., :3, 2]
    z_axes = frames[..., :-1, :3, 2]  # joint i rotates about z of frame i-1
    origins = frames[..., :-1, :3, 3]
    jac = np.empty(np.shape(q)[:-1] + (6, N_JOINTS))
    jac[..., :3, :] = np.swapaxes(np.cross(z_axes, p_tip[..., None, :] - origins), -1, -2)
    jac[..., 3:, :] = np.swapaxes(z_axes, -1, -2)
    tip = flange.copy()
    tip[..., :3, 3] = p_tip
    return jac, tip


def downward_pose_error(q: np.ndarray, goal_tip_position: np.ndarray, cup_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Task-space error ``[..., 6]`` (position, axis-alignment rotation) toward "tip at goal, cup pointing down";
    and the Jacobian."""
    jac, tip = tip_jacobian(q, cup_length_m)
    position_error = np.asarray(goal_tip_position) - tip[..., :3, 3]
    rotation_error = np.cross(tip[..., :3, 2], DOWN)  # rotation vector taking the cup axis onto straight down
    return np.concatenate([position_error, rotation_error], axis=-1), jac


def dls_step(error: np.ndarray, jac: np.ndarray, damping: float) -> np.ndarray:
    """Damped-least-squares joint update ``J^T (J J^T + lambda^2 I)^-1 e`` for batched errors and Jacobians."""
    jjt = jac @ np.swapaxes(jac, -1, -2) + (damping**2) * np.eye(jac.shape[-2])
    return (np.swapaxes(jac, -1, -2) @ np.linalg.solve(jjt, error[..., None]))[..., 0]


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_downward_ik`: joint vectors, convergence flags and residual position error (m)."""

    q: np.ndarray
    converged: np.ndarray
    position_error_m: np.ndarray
    angle_error_deg: np.ndarray


def solve_downward_ik(
    goal_tip_position: np.ndarray,
    q_seed: np.ndarray,
    cup_length_m: float = 0.05,
    iterations: int = 300,
    damping: float = 0.05,
    max_step_rad: float = 0.2,
    position_tol_m: float = 1e-3,
    angle_tol_deg: float = 1.0,
) -> IKResult:
    """Batched DLS IK for "cup tip at goal, cup axis straight down" (yaw about the vertical left free).

    ``goal_tip_position`` is ``[..., 3]``; ``q_seed`` is ``[6]`` or broadcastable to ``[..., 6]``.
    Iterates from the seed, so the solution stays on the seed's elbow/wrist branch.
    """
    goal = np.asarray(goal_tip_position, dtype=np.float64)
    q = np.broadcast_to(np.asarray(q_seed, dtype=np.float64), goal.shape[:-1] + (N_JOINTS,)).copy()
    for _ in range(iterations):
        error, jac = downward_pose_error(q, goal, cup_length_m)
        dq = dls_step(error, jac, damping)
        norm = np.max(np.abs(dq), axis=-1, keepdims=True)
        q += dq * np.minimum(1.0, max_step_rad / np.maximum(norm, 1e-12))
    q = np.clip(q, -UR5_JOINT_LIMIT, UR5_JOINT_LIMIT)
    tip = forward_kinematics(q, cup_length_m).tip
    position_error = np.linalg.norm(goal - tip[..., :3, 3], axis=-1)
    angle_error = np.degrees(np.arccos(np.clip(-tip[..., 2, 2], -1.0, 1.0)))
    converged = (position_error <= position_tol_m) & (angle_error <= angle_tol_deg)
    return IKResult(q=q, converged=converged, position_error_m=position_error, angle_error_deg=angle_error)
