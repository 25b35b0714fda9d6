"""A thin PyBullet wrapper that owns its own physics client (never the global default) and names bodies."""

from __future__ import annotations

import os
import tempfile
import weakref
from collections.abc import Sequence

import numpy as np
import pybullet as p


def _disconnect(client: int) -> None:
    if p.isConnected(client):
        p.disconnect(client)


class BulletSim:
    """One headless PyBullet client: body creation, stepping, contact queries and off-screen rendering."""

    def __init__(self, timestep_s: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        self.client = p.connect(p.DIRECT)
        # an env dropped without close() still releases its client (and its memory) when it is collected
        self._finalizer = weakref.finalize(self, _disconnect, self.client)
        self.bodies: dict[str, int] = {}
        p.setTimeStep(timestep_s, physicsClientId=self.client)
        p.setGravity(0, 0, gravity, physicsClientId=self.client)

    def close(self) -> None:
        """Disconnects the client; safe to call twice."""
        self._finalizer()
        self.client = None

    @property
    def closed(self) -> bool:
        return self.client is None

    def load_urdf_text(self, name: str, urdf: str, fixed_base: bool = True, self_collision: bool = True) -> int:
        """Loads a URDF given as text (written to a temporary file that is removed at once)."""
        fd, path = tempfile.mkstemp(suffix=".urdf")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(urdf)
            flags = p.URDF_USE_SELF_COLLISION if self_collision else 0
            body = p.loadURDF(path, useFixedBase=fixed_base, flags=flags, physicsClientId=self.client)
        finally:
            os.remove(path)
        self.bodies[name] = body
        return body

    def create_ground(self, name: str = "ground") -> int:
        """An infinite static plane at z = 0."""
        shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        visual = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[2, 2, 0.001], rgbaColor=[0.85, 0.85, 0.82, 1], physicsClientId=self.client
        )
        body = p.createMultiBody(0, shape, visual, basePosition=[0, 0, 0], physicsClientId=self.client)
        self.bodies[name] = body
        return body

    def create_cylinder(self, name: str, radius: float, height: float, position: Sequence[float], rgba: Sequence[float]) -> int:
        """A static (mass 0) upright cylinder centred at ``position``."""
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=self.client)
        visual = p.createVisualShape(
            p.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=list(rgba), physicsClientId=self.client
        )
        body = p.createMultiBody(0, shape, visual, basePosition=list(position), physicsClientId=self.client)
        self.bodies[name] = body
        return body

    def set_base_position(self, name: str, position: Sequence[float]) -> None:
        p.resetBasePositionAndOrientation(self.bodies[name], list(position), [0, 0, 0, 1], physicsClientId=self.client)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)

    def update_contacts(self) -> None:
        """Recomputes contacts without stepping physics (needed after joints are set directly)."""
        p.performCollisionDetection(physicsClientId=self.client)

    def contacts(self, body: str) -> list[tuple[int, int, int, int]]:
        """Current contacts of a body as (bodyA, bodyB, linkA, linkB), from the last step or update."""
        points = p.getContactPoints(bodyA=self.bodies[body], physicsClientId=self.client)
        return [(c[1], c[2], c[3], c[4]) for c in points]

    def render(
        self,
        width: int,
        height: int,
        target: Sequence[float],
        distance: float,
        yaw_deg: float,
        pitch_deg: float,
        fov_deg: float = 50.0,
    ) -> np.ndarray:
        """RGB image ``[height, width, 3]`` (uint8) from an orbit camera, by the headless TinyRenderer."""
        view = p.computeViewMatrixFromYawPitchRoll(
            list(target), distance, yaw_deg, pitch_deg, 0.0, 2, physicsClientId=self.client
        )
        proj = p.computeProjectionMatrixFOV(fov_deg, width / height, 0.01, 10.0, physicsClientId=self.client)
        _, _, rgba, _, _ = p.getCameraImage(
            width, height, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0, physicsClientId=self.client
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3].copy()
