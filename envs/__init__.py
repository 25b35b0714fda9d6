"""The UR5 suction-reach task: a Gymnasium env, its per-joint PettingZoo view, kinematics and a scripted reference policy.

Importing the package registers ``UR5SuctionReach-v0`` with Gymnasium::

    import gymnasium, envs
    env = gymnasium.make("UR5SuctionReach-v0", target_sampling="box")

The package's names load on first use (PEP 562), so ``envs.config`` (``EnvConfig``) and ``envs.rollout``
(``ROW_KEYS``) import without pybullet: the analysis wing reads typed configs and row keys from them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

import gymnasium

if TYPE_CHECKING:
    from .config import EnvConfig
    from .kinematics import Poses, forward_kinematics
    from .parallel import UR5SuctionParallelEnv
    from .scripted import ScriptedIKPolicy
    from .ur5_env import UR5SuctionEnv

ENV_ID = "UR5SuctionReach-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="envs.ur5_env:UR5SuctionEnv")

_HOMES = {
    "EnvConfig": "config",
    "Poses": "kinematics",
    "forward_kinematics": "kinematics",
    "UR5SuctionParallelEnv": "parallel",
    "ScriptedIKPolicy": "scripted",
    "UR5SuctionEnv": "ur5_env",
}
__all__ = ["ENV_ID", "EnvConfig", "Poses", "ScriptedIKPolicy", "UR5SuctionEnv", "UR5SuctionParallelEnv", "forward_kinematics"]


def __getattr__(name: str):
    """Imports a name's module the first time the name is used (PEP 562)."""
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])
