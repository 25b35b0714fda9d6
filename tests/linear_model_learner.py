"""A second outside learner, written from README's "A learner of your own: the contract" alone (not from the harness's
code): run as ``--algos linear_model_learner:linear_model`` with this folder on ``PYTHONPATH``.

It learns a linear model of how the cup tip moves with the joint steps (least squares on the stored transitions,
refitted every ``REFIT_EVERY`` steps: its own schedule) and acts by the step that model says brings the tip toward the
target, plus exploration noise from its own seeded generator. Small, deterministic for its seed, and it uses what the
contract documents: the observation layout, the call order, ``terminated``, the step counts, checkpoints, the policy
file and a display label.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

TIP, TARGET_MINUS_TIP = slice(6, 9), slice(15, 18)  # the contract's observation layout
REFIT_EVERY = 200
NOISE = 0.3
RIDGE = 1e-3


class LinearModel:
    """tip(t+1) - tip(t) ~ action @ jacobian: fitted by ridge regression, inverted by least squares to act."""

    label = "Linear model (example)"

    def __init__(self, action_dim: int, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.jacobian = np.zeros((action_dim, 3))
        self.gram = RIDGE * np.eye(action_dim)  # sufficient statistics of the regression, not the transitions
        self.moment = np.zeros((action_dim, 3))
        self.env_steps, self.updates, self.episodes_seen = 0, 0, 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        wanted = np.asarray(obs)[TARGET_MINUS_TIP]
        action, *_ = np.linalg.lstsq(self.jacobian.T, wanted, rcond=None)
        if explore:
            action = action + NOISE * self.rng.standard_normal(action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def store(self, transition: Any) -> None:
        action = np.asarray(transition.action, np.float64).reshape(-1)
        moved = np.asarray(transition.next_state)[TIP] - np.asarray(transition.state)[TIP]
        self.gram += np.outer(action, action)
        self.moment += np.outer(action, moved)
        self.env_steps += 1
        self.episodes_seen += bool(transition.terminated)  # ends on its own; time-limit ends are not flagged

    def update(self) -> dict[str, float]:
        if self.env_steps % REFIT_EVERY:
            return {}
        self.jacobian = np.linalg.solve(self.gram, self.moment)
        self.updates += 1
        return {"jacobian_norm": float(np.linalg.norm(self.jacobian))}

    def state_dict(self) -> dict[str, Any]:
        return {
            "jacobian": self.jacobian,
            "gram": self.gram,
            "moment": self.moment,
            "counts": (self.env_steps, self.updates, self.episodes_seen),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.jacobian, self.gram, self.moment = state["jacobian"], state["gram"], state["moment"]
        self.env_steps, self.updates, self.episodes_seen = state["counts"]
        self.rng.bit_generator.state = state["rng"]

    def policy_state_dict(self) -> dict[str, Any]:
        return {"jacobian": torch.from_numpy(self.jacobian.copy())}

    def load_policy_state_dict(self, state: dict[str, Any]) -> None:
        self.jacobian = state["jacobian"].numpy()


def linear_model(env, config, seed: int) -> LinearModel:
    """The factory: ``factory(env, config, seed)``; it reads only the action size from the env."""
    return LinearModel(env.action_space.shape[0], seed)
