"""The UR5 with its suction cup inside a :class:`BulletSim`: set or command joints, read the cup tip, detect collisions."""

from __future__ import annotations

import numpy as np
import pybullet as p

from .kinematics import N_JOINTS, UR5_JOINT_LIMIT, UR5_MAX_TORQUE
from .sim import BulletSim
from .urdf import TIP_LINK, ur5_suction_urdf

BASE_LINK = -1
# Only the base may touch the ground. Self-collision covers every link pair but parent-child (PyBullet's
# rule); no other pair touches by construction (tests/test_robot.py checks the home and zero poses).
GROUNDED_LINKS = (BASE_LINK,)
_ZERO_VELOCITIES = [[0.0]] * N_JOINTS


class UR5Suction:
    """UR5 arm (joint zero = DH zero) with a suction cup; ``name`` is its body name in the sim."""

    def __init__(self, sim: BulletSim, cup_length_m: float, cup_radius_m: float, name: str = "ur5") -> None:
        self.sim, self.name = sim, name
        self.body = sim.load_urdf_text(name, ur5_suction_urdf(cup_length_m, cup_radius_m))
        self.joint_indices = list(range(N_JOINTS))
        for j in self.joint_indices:  # PyBullet's default velocity motors would fight POSITION_CONTROL and resets
            p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, force=0, physicsClientId=sim.client)

    def set_joint_positions(self, q: np.ndarray) -> None:
        """Teleports the joints to ``q`` (rad) with zero velocity."""
        p.resetJointStatesMultiDof(
            self.body, self.joint_indices, [[v] for v in q.tolist()], _ZERO_VELOCITIES, physicsClientId=self.sim.client
        )

    def command_joint_positions(self, q: np.ndarray, position_gain: float = 0.3) -> None:
        """Sets POSITION_CONTROL motor targets, limited by the UR5's rated torques (dynamic mode)."""
        p.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            p.POSITION_CONTROL,
            targetPositions=[float(v) for v in q],
            forces=UR5_MAX_TORQUE.tolist(),
            positionGains=[position_gain] * N_JOINTS,
            physicsClientId=self.sim.client,
        )

    def joint_positions(self) -> np.ndarray:
        states = p.getJointStates(self.body, self.joint_indices, physicsClientId=self.sim.client)
        return np.array([s[0] for s in states])

    def clip_to_limits(self, q: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q, -UR5_JOINT_LIMIT), UR5_JOINT_LIMIT)

    def tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Cup-tip position (m) and cup axis (unit vector along the flange z-axis), in the world frame."""
        state = p.getLinkState(self.body, TIP_LINK, computeForwardKinematics=1, physicsClientId=self.sim.client)
        x, y, z, w = state[5]  # the third column of the quaternion's rotation matrix
        axis = (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))
        return np.array(state[4]), np.array(axis)

    def in_collision(self, ground: str) -> bool:
        """True when the arm touches itself or the ground (contacts from the last physics step or update)."""
        ground_body = self.sim.bodies[ground]
        for point in p.getContactPoints(bodyA=self.body, physicsClientId=self.sim.client):
            body_b, link_a = point[2], point[3]
            if body_b == self.body or (body_b == ground_body and link_a not in GROUNDED_LINKS):
                return True
        return False
