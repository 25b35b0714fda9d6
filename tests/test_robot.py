"""The generated URDF and the robot's collision rules."""

import numpy as np
import pybullet as p

from envs.kinematics import UR5_JOINT_LIMIT, UR5_LINK_MASSES, forward_kinematics
from envs.urdf import ur5_suction_urdf


def test_urdf_carries_the_manufacturers_masses_and_limits(env):
    for j, mass in enumerate(UR5_LINK_MASSES):
        assert p.getDynamicsInfo(env.robot.body, j, physicsClientId=env.sim.client)[0] == np.float64(mass)
        info = p.getJointInfo(env.robot.body, j, physicsClientId=env.sim.client)
        assert info[2] == p.JOINT_REVOLUTE
        assert (info[8], info[9]) == (-UR5_JOINT_LIMIT, UR5_JOINT_LIMIT)


def test_urdf_text_is_deterministic():
    assert ur5_suction_urdf() == ur5_suction_urdf()
    assert ur5_suction_urdf(cup_length_m=0.07) != ur5_suction_urdf()


def test_home_pose_points_down_and_is_collision_free(env):
    tip = forward_kinematics(env.home_q, env.config.cup_length_m).tip
    assert tip[2, 2] < -0.9999 and 0.25 < tip[2, 3] < 0.4
    assert np.degrees(np.arctan2(tip[1, 3], tip[0, 3])) == np.clip(np.degrees(np.arctan2(tip[1, 3], tip[0, 3])), 30, 60)
    assert not env._collides_at(env.home_q)


def test_no_link_pair_touches_by_construction(env):
    # At the zero pose the arm lies stretched just above the ground plane: only ground contacts, no self contact.
    env.robot.set_joint_positions(np.zeros(6))
    env.sim.update_contacts()
    assert all(b != env.robot.body for _, b, _, _ in env.sim.contacts(env.robot.name))


def test_folding_the_arm_into_itself_is_a_collision(env):
    # Elbow folded fully back: the forearm and wrist pass through the upper arm and shoulder.
    folded = env.home_q.copy()
    folded[2] = np.radians(175)
    folded[3] = np.radians(-200)
    assert env._collides_at(folded)


def test_cup_on_the_ground_is_a_collision_and_the_base_is_not(env):
    q = env.home_q.copy()
    assert not env._collides_at(q)
    q[1] += 0.7  # shoulder down: the cup reaches the floor
    tip = forward_kinematics(q, env.config.cup_length_m).tip
    assert tip[2, 3] < 0
    assert env._collides_at(q)
