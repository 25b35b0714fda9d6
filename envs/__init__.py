"""The UR5 suction-reach task: a Gymnasium env, its per-joint PettingZoo view, kinematics and a scripted reference policy.

Importing the package registers ``UR5SuctionReach-v0`` with Gymnasium::

    import gymnasium, envs
    env = gymnasium.make("UR5SuctionReach-v0", target_sampling="box")
"""

import gymnasium

from .config import EnvConfig
from .kinematics import Poses, forward_kinematics
from .parallel import UR5SuctionParallelEnv
from .scripted import ScriptedIKPolicy
from .ur5_env import UR5SuctionEnv

ENV_ID = "UR5SuctionReach-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="envs.ur5_env:UR5SuctionEnv")

__all__ = ["ENV_ID", "EnvConfig", "Poses", "ScriptedIKPolicy", "UR5SuctionEnv", "UR5SuctionParallelEnv", "forward_kinematics"]
