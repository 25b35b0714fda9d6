"""A minimal training loop for the learner tests (the harness has the full one)."""

from __future__ import annotations

from algorithms import Transition, make_learner
from envs.parallel import agent_observations
from harness.cast import wiring
from harness.run.agents import dims_for


def train(env, algo_id: str, config, seed: int, episodes: int) -> tuple[object, list[bool], list[dict]]:
    """Trains for a number of episodes; returns the learner, per-episode success and the update diagnostics."""
    spec = wiring(algo_id)
    n = env.action_space.shape[0]
    learner = make_learner(spec, dims_for(env, spec.multi_agent), config, seed)
    view = (lambda o: agent_observations(o, n)) if spec.multi_agent else (lambda o: o)
    successes, diagnostics = [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed * 100_000 + episode)
        done = False
        while not done:
            action = learner.act(view(obs), explore=True)
            next_obs, reward, terminated, truncated, info = env.step(action.reshape(n))
            learner.store(Transition(view(obs), obs, action, reward, view(next_obs), next_obs, terminated))
            d = learner.update()
            if d:
                diagnostics.append(d)
            obs, done = next_obs, terminated or truncated
        successes.append(bool(info["is_success"]))
    return learner, successes, diagnostics


def evaluate(env, learner, multi_agent: bool, episodes: int, first_seed: int = 10**6) -> float:
    """Success rate of the deterministic policy on seeded episodes."""
    n = env.action_space.shape[0]
    wins = 0
    for episode in range(episodes):
        obs, info = env.reset(seed=first_seed + episode)
        done = False
        while not done:
            action = learner.act(agent_observations(obs, n) if multi_agent else obs, explore=False)
            obs, _, terminated, truncated, info = env.step(action.reshape(n))
            done = terminated or truncated
        wins += info["is_success"]
    return wins / episodes
