"""stable-baselines3's DDPG and TD3 as off-the-shelf peers, behind the harness's Agent protocol.

They train in the harness's own loop - the same env, episodes, evaluation targets, checkpoints and store as our
learners - so a peer's row differs from ours only by the learner. Run them as outside learners::

    pip install -e .[peers]
    python -m harness run --profile tune_test --algos peers.sb3:sb3_td3 --seeds 2000-2002 --stack 1

What they take from the run's config: the hidden sizes (``net_arch``), the update schedule (``train_freq`` =
``learner.train_every``, ``gradient_steps``) and the replay size. Everything else is SB3's default (learning rate
1e-3, batch 256, tau 0.005, gamma 0.99, 100 random steps first; TD3's policy delay 2 and target noise 0.2), and
exploration is Gaussian noise of sigma 0.1 (SB3 adds none by default; 0.1 is the RL Zoo's choice for both).

SB3 draws from numpy's and torch's global random streams (replay sampling, noise); a peer swaps in streams of its
own around every call that draws, so its results depend neither on what else runs in the process nor on a resume.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

EXPLORATION_SIGMA = 0.1
BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


class _Spaces(gymnasium.Env):
    """The env's spaces only: SB3 builds its networks from them; the harness, not SB3, steps the env."""

    def __init__(self, observation_space: gymnasium.Space, action_space: gymnasium.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        raise RuntimeError("the harness steps the env; SB3 only sees its spaces")

    def step(self, action):
        raise RuntimeError("the harness steps the env; SB3 only sees its spaces")


class SB3Peer:
    """One SB3 off-policy model driven step by step: act, store, update as SB3's own ``learn`` loop would."""

    multi_agent = False

    def __init__(
        self,
        algorithm: type[OffPolicyAlgorithm],
        env: gymnasium.Env,
        config: Any,
        seed: int,
        overrides: dict[str, Any] | None = None,
        sigma: float = EXPLORATION_SIGMA,
    ) -> None:
        """``overrides``: further arguments of the SB3 model (the calibration's common setting: learning rate, gamma,
        tau, batch, ``learning_starts``); ``sigma``: the exploration noise."""
        learner = config.learner
        n = env.action_space.shape[0]
        outside = _global_streams()
        self.model = algorithm(
            "MlpPolicy",
            _Spaces(env.observation_space, env.action_space),
            buffer_size=learner.buffer_size,
            train_freq=learner.train_every,
            gradient_steps=learner.gradient_steps,
            action_noise=NormalActionNoise(np.zeros(n), sigma * np.ones(n)),
            policy_kwargs={"net_arch": list(learner.hidden_sizes)},
            seed=seed,
            device="cpu",
            **(overrides or {}),
        )
        self.model.set_logger(configure(None, []))
        self.streams = _global_streams()  # as SB3 seeded them
        _set_global_streams(outside)
        self.env_steps, self.updates = 0, 0

    @contextlib.contextmanager
    def _own_streams(self) -> Iterator[None]:
        outside = _global_streams()
        _set_global_streams(self.streams)
        try:
            yield
        finally:
            self.streams = _global_streams()
            _set_global_streams(outside)

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        model = self.model
        if not explore:
            return model.predict(obs, deterministic=True)[0]
        with self._own_streams():  # SB3's _sample_action, for one env
            if self.env_steps < model.learning_starts:
                action = model.action_space.sample()
            else:
                action = model.predict(obs, deterministic=False)[0]
            scaled = np.clip(model.policy.scale_action(action) + model.action_noise(), -1, 1)
        return model.policy.unscale_action(scaled)

    def store(self, transition: Any) -> None:
        action = self.model.policy.scale_action(np.asarray(transition.action).reshape(1, -1))
        # a step-limit cut is not terminal: ``terminated`` alone ends bootstrapping (SB3's timeout handling)
        self.model.replay_buffer.add(
            transition.state[None], transition.next_state[None], action, np.array([transition.reward]),
            np.array([transition.terminated]), [{}],
        )  # fmt: skip
        self.env_steps += 1
        self.model.num_timesteps = self.env_steps

    def update(self) -> dict[str, float]:
        model = self.model
        if self.env_steps % model.train_freq.frequency or self.env_steps <= model.learning_starts:
            return {}
        with self._own_streams():
            model.train(gradient_steps=model.gradient_steps, batch_size=model.batch_size)
        self.updates += model.gradient_steps
        logged = model.logger.name_to_value
        return {key.split("/")[1]: float(value) for key, value in logged.items() if key.endswith("_loss")}

    def state_dict(self) -> dict[str, Any]:
        model, buffer = self.model, self.model.replay_buffer
        filled = buffer.buffer_size if buffer.full else buffer.pos
        return {
            "policy": model.policy.state_dict(),
            "actor_optimizer": model.actor.optimizer.state_dict(),
            "critic_optimizer": model.critic.optimizer.state_dict(),
            "buffer": {name: getattr(buffer, name)[:filled].copy() for name in BUFFER_FIELDS},
            "buffer_pos": buffer.pos,
            "buffer_full": buffer.full,
            "n_updates": model._n_updates,
            "action_space_rng": model.action_space.np_random.bit_generator.state,
            "streams": self.streams,
            "env_steps": self.env_steps,
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        model, buffer = self.model, self.model.replay_buffer
        model.policy.load_state_dict(state["policy"])
        model.actor.optimizer.load_state_dict(state["actor_optimizer"])
        model.critic.optimizer.load_state_dict(state["critic_optimizer"])
        for name, values in state["buffer"].items():
            getattr(buffer, name)[: len(values)] = values
        buffer.pos, buffer.full = state["buffer_pos"], state["buffer_full"]
        model._n_updates = state["n_updates"]
        model.action_space.np_random.bit_generator.state = state["action_space_rng"]
        self.streams = state["streams"]
        self.env_steps, self.updates = state["env_steps"], state["updates"]
        model.num_timesteps = self.env_steps

    def policy_state_dict(self) -> dict[str, Any]:
        return self.model.actor.state_dict()

    def load_policy_state_dict(self, state: dict[str, Any]) -> None:
        self.model.actor.load_state_dict(state)


def _global_streams() -> dict[str, Any]:
    """numpy's and torch's global random states, as plain data a checkpoint can hold."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return {"numpy": [name, keys, pos, has_gauss, cached], "torch": torch.get_rng_state()}


def _set_global_streams(streams: dict[str, Any]) -> None:
    np.random.set_state(tuple(streams["numpy"]))
    torch.set_rng_state(streams["torch"])


def sb3_ddpg(env: gymnasium.Env, config: Any, seed: int) -> SB3Peer:
    """stable-baselines3's DDPG (the factory ``--algos peers.sb3:sb3_ddpg`` calls)."""
    return SB3Peer(DDPG, env, config, seed)


def sb3_td3(env: gymnasium.Env, config: Any, seed: int) -> SB3Peer:
    """stable-baselines3's TD3 (the factory ``--algos peers.sb3:sb3_td3`` calls)."""
    return SB3Peer(TD3, env, config, seed)
