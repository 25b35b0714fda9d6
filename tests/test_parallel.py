"""The per-joint multi-agent view: PettingZoo's parallel API test, observations, the shared reward."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from envs import UR5SuctionParallelEnv
from envs.parallel import AGENTS, agent_observations


def test_pettingzoo_parallel_api():
    with pytest.warns(UserWarning, match=r"reset options \['options'\] are not UR5 options"):  # PettingZoo's dummy option
        parallel_api_test(UR5SuctionParallelEnv(), num_cycles=300)


def test_agent_observation_is_global_state_plus_own_joint_plus_id():
    penv = UR5SuctionParallelEnv()
    obs, infos = penv.reset(seed=4)
    state = penv.state()
    for i, agent in enumerate(AGENTS):
        o = obs[agent]
        assert o.shape == penv.observation_space(agent).shape == (25,)
        np.testing.assert_array_equal(o[:18], state)
        assert o[18] == state[i]
        np.testing.assert_array_equal(o[19:], np.eye(6)[i])
        assert set(infos[agent]) >= {"is_success", "collision"}


def test_batched_agent_observations(rng):
    g = rng.normal(size=(3, 4, 18)).astype(np.float32)
    per_agent = agent_observations(g)
    assert per_agent.shape == (3, 4, 6, 25)
    np.testing.assert_array_equal(per_agent[1, 2], agent_observations(g[1, 2]))


def test_joint_actions_reach_their_joints_and_the_reward_is_shared():
    penv = UR5SuctionParallelEnv()
    penv.reset(seed=0)
    q0 = penv.env.q.copy()
    actions = {agent: np.array([0.1 * (i + 1)], np.float32) for i, agent in enumerate(AGENTS)}
    _, rewards, terminations, truncations, _ = penv.step(actions)
    np.testing.assert_allclose(penv.env.q - q0, 0.1 * np.arange(1, 7) * penv.env.config.max_joint_step_rad, atol=1e-12)
    assert len(set(rewards.values())) == 1
    assert not any(terminations.values()) and not any(truncations.values())


def test_bad_agent_actions_are_refused():
    penv = UR5SuctionParallelEnv()
    penv.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        penv.step({"joint_1": np.zeros(1)})
    with pytest.raises(ValueError, match="exactly 1"):
        penv.step({agent: np.zeros(2) for agent in AGENTS})
    with pytest.raises(ValueError, match="NaN"):
        penv.step({agent: np.array([np.nan]) for agent in AGENTS})
