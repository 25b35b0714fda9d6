"""Each algorithm learns a small task that a correct implementation solves quickly: a 2-joint planar reach."""

import numpy as np
import pytest
from learning import evaluate, train
from planar import PlanarReachEnv

from algorithms import LearnerConfig
from harness.cast import ABLATIONS, PAPER_ALGORITHMS, wiring

# The planar task is tiny: pinned to one gradient step per 4 env steps, the schedule these budgets were set with.
CONFIG = LearnerConfig(warmup_steps=500, noise_decay_steps=5_000, per_beta_steps=10_000, train_every=4)


def _random_policy_success(env, episodes=50):
    wins = 0
    rng = np.random.default_rng(0)
    for episode in range(episodes):
        env.reset(seed=10**6 + episode)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.n))
            done = terminated or truncated
        wins += info["is_success"]
    return wins / episodes


def _learns(algo_id):
    env = PlanarReachEnv(n_joints=2)
    learner, successes, diagnostics = train(env, algo_id, CONFIG, seed=0, episodes=200)
    success = evaluate(env, learner, wiring(algo_id).multi_agent, episodes=50)
    assert _random_policy_success(env) <= 0.2
    assert success >= 0.6, f"{algo_id}: evaluation success {success:.2f} after {learner.env_steps} steps"
    assert all(np.isfinite(v) for d in diagnostics for v in d.values())


@pytest.mark.parametrize("algo_id", PAPER_ALGORITHMS)
def test_paper_algorithms_learn_the_planar_reach(algo_id):
    _learns(algo_id)


@pytest.mark.slow
@pytest.mark.parametrize("algo_id", ABLATIONS)
def test_ablations_learn_the_planar_reach(algo_id):
    _learns(algo_id)
