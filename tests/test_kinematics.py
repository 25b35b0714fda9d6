"""The project's numpy DH kinematics against PyBullet's link poses, finite differences and IK round trips."""

import numpy as np
import pybullet as p
import pytest

from envs.kinematics import UR5_A, UR5_D, forward_kinematics, joint_frames, solve_downward_ik, tip_jacobian
from envs.urdf import FLANGE_LINK, TIP_LINK


def _bullet_pose(env, link, q):
    env.robot.set_joint_positions(q)
    state = p.getLinkState(env.robot.body, link, computeForwardKinematics=1, physicsClientId=env.sim.client)
    return np.array(state[4]), np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)


def test_pybullet_link_poses_equal_numpy_dh_fk(env, rng):
    qs = rng.uniform(-2 * np.pi, 2 * np.pi, size=(200, 6))
    poses = forward_kinematics(qs, env.config.cup_length_m)
    for q, flange, tip in zip(qs, poses.flange, poses.tip):
        position, rotation = _bullet_pose(env, FLANGE_LINK, q)
        np.testing.assert_allclose(position, flange[:3, 3], atol=1e-6, rtol=0)
        np.testing.assert_allclose(rotation, flange[:3, :3], atol=1e-6, rtol=0)
        tip_position, _ = _bullet_pose(env, TIP_LINK, q)
        np.testing.assert_allclose(tip_position, tip[:3, 3], atol=1e-6, rtol=0)


def test_zero_pose_matches_the_published_dh_table():
    # At q = 0 the UR5 lies stretched along -x: x = a2 + a3, y = -(d4 + d6), z = d1 - d5.
    flange = forward_kinematics(np.zeros(6)).flange
    np.testing.assert_allclose(flange[:3, 3], [UR5_A[1] + UR5_A[2], -(UR5_D[3] + UR5_D[5]), UR5_D[0] - UR5_D[4]], atol=1e-12)


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_fk_accepts_any_batch_shape(batch, rng):
    q = rng.uniform(-3, 3, size=batch + (6,))
    poses = forward_kinematics(q)
    assert poses.flange.shape == batch + (4, 4) and poses.tip.shape == batch + (4, 4)
    flat_q, flat_tip = q.reshape(-1, 6), poses.tip.reshape(-1, 4, 4)
    for qi, ti in zip(flat_q, flat_tip):
        np.testing.assert_array_equal(forward_kinematics(qi).tip, ti)
    np.testing.assert_allclose(poses.tip[..., :3, 3] - poses.flange[..., :3, 3], 0.05 * poses.flange[..., :3, 2], atol=1e-12)


def test_fk_rejects_wrong_joint_count():
    with pytest.raises(ValueError, match="last axis of 6"):
        forward_kinematics(np.zeros(5))


def test_jacobian_matches_finite_differences(rng):
    q = rng.uniform(-3, 3, size=6)
    jac, _ = tip_jacobian(q)
    eps = 1e-7
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        plus, minus = joint_frames(q + dq)[-1], joint_frames(q - dq)[-1]
        tip_plus = plus[:3, 3] + 0.05 * plus[:3, 2]
        tip_minus = minus[:3, 3] + 0.05 * minus[:3, 2]
        np.testing.assert_allclose(jac[:3, j], (tip_plus - tip_minus) / (2 * eps), atol=1e-6)
        # angular column: d(axis)/dq_j = omega_j x axis
        axis_rate = (plus[:3, 2] - minus[:3, 2]) / (2 * eps)
        np.testing.assert_allclose(np.cross(jac[3:, j], plus[:3, 2]), axis_rate, atol=1e-6)


def test_downward_ik_reaches_goals_with_cup_down():
    goals = np.array([[0.3, 0.4, 0.05], [0.5, 0.2, 0.1], [0.25, 0.6, 0.3]])
    home = np.radians([-145.0, -90.0, 100.0, -100.0, -90.0, 0.0])
    result = solve_downward_ik(goals, home)
    assert result.converged.all()
    tip = forward_kinematics(result.q).tip
    np.testing.assert_allclose(tip[:, :3, 3], goals, atol=1e-3)
    assert np.all(tip[:, 2, 2] < -np.cos(np.radians(1.0)))
