"""One trial = (algorithm, seed, profile): train, evaluate on the fixed targets, record, checkpoint, resume.

The trial only writes files (see :mod:`harness.store`); a sweep schedules trials and aggregation reads files.
"""

from __future__ import annotations

import datetime as dt
import functools
import importlib.metadata
import platform
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
import torch

from algorithms import Dims, Transition, get_spec, make_learner
from envs import ScriptedIKPolicy, UR5SuctionEnv
from envs.parallel import agent_observations

from .config import RunConfig
from .store import claim_trial, is_complete, read_json, write_json, write_table, write_torch

SCRIPTED = "scripted_ik"
RANDOM = "random"
REFERENCES = (SCRIPTED, RANDOM)
EPISODE_COLUMNS = [
    "episode", "env_steps", "updates", "return", "success", "collision", "min_horizontal_distance_m",
    "final_horizontal_distance_m", "final_height_m", "final_angle_deg", "length", "wall_time_s",
]
EVAL_COLUMNS = [
    "episode", "env_steps", "success_rate", "collision_rate", "return", "min_horizontal_distance_m",
    "final_horizontal_distance_m", "final_height_m", "final_angle_deg", "length",
]
DEPENDENCIES = ("numpy", "torch", "pybullet", "gymnasium", "pettingzoo", "pandas", "joblib", "scipy")


class ReferenceAgent:
    """A fixed policy behind the learner protocol (it acts and learns nothing): the scripted IK ceiling or a uniform random floor."""

    def __init__(self, act: Callable[[np.ndarray], np.ndarray]) -> None:
        self._act, self.env_steps, self.updates = act, 0, 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        return self._act(obs)

    def store(self, transition: Transition) -> None:
        self.env_steps += 1

    def update(self) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {"env_steps": self.env_steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env_steps = state["env_steps"]

    def policy_state_dict(self) -> dict[str, Any]:
        return {}


def dims_for(env: Any, multi_agent: bool) -> Dims:
    """Learner sizes for a Box env: one agent on the global observation, or one agent per action dimension
    on the per-joint observations of :func:`envs.parallel.agent_observations`."""
    obs_dim, n = env.observation_space.shape[0], env.action_space.shape[0]
    if multi_agent:
        return Dims(n, agent_observations(np.zeros(obs_dim), n).shape[-1], obs_dim, 1)
    return Dims(1, obs_dim, obs_dim, n)


def observation_view(dims: Dims, multi_agent: bool) -> Callable[[np.ndarray], np.ndarray]:
    """How agent observations ``[batch, n_agents, obs_dim]`` follow from global observations ``[batch, D]``, so the
    replay need not store them: the per-joint views, or the global observation itself for the single agent."""
    if multi_agent:
        return functools.partial(agent_observations, n_agents=dims.n_agents)
    return functools.partial(np.expand_dims, axis=1)


def build_agent(algo: str, env: UR5SuctionEnv, config: RunConfig, seed: int) -> tuple[Any, bool]:
    """The learner (or the scripted reference) for ``algo``, and whether it takes per-joint observations."""
    if algo == SCRIPTED:
        return ReferenceAgent(ScriptedIKPolicy(env.config).act), False
    if algo == RANDOM:
        rng = np.random.default_rng(seed)
        return ReferenceAgent(lambda obs: rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)), False
    spec = get_spec(algo)
    dims = dims_for(env, spec.multi_agent)
    return make_learner(algo, dims, config.learner, seed, obs_from_state=observation_view(dims, spec.multi_agent)), spec.multi_agent


def episode_seed(seed: int, episode: int) -> int:
    """The env seed of training episode ``episode`` of trial ``seed``: resumable without saving the env's RNG."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def evaluation_targets(env: UR5SuctionEnv, n: int, seed: int) -> np.ndarray:
    """The fixed evaluation set ``[n, 2]``: the same targets for every algorithm and seed of a profile."""
    rng = np.random.default_rng(seed)
    return np.array([env.region.sample(rng) for _ in range(n)])


@dataclass
class EpisodeTimes:
    """Seconds of training spent inside ``env.step`` and inside the learner's ``update`` (gradient steps);
    the rest of a trial's wall time (acting, storing, evaluation, bookkeeping) is overhead."""

    env_s: float = 0.0
    update_s: float = 0.0


def run_episode(env, agent, multi_agent: bool, explore: bool, reset_kwargs: dict, times: EpisodeTimes | None = None) -> dict[str, Any]:
    """Runs one episode; stores transitions and updates when exploring. Returns the episode's row values."""
    n = env.action_space.shape[0]
    view = (lambda o: agent_observations(o, n)) if multi_agent else (lambda o: o)
    clock = time.perf_counter
    obs, info = env.reset(**reset_kwargs)
    agent_obs = view(obs)
    total, length, min_horizontal, done = 0.0, 0, info["horizontal_distance_m"], False
    while not done:
        action = agent.act(agent_obs, explore)
        t0 = clock()
        next_obs, reward, terminated, truncated, info = env.step(action.reshape(n))
        t1 = clock()
        next_agent_obs = view(next_obs)
        if explore:
            agent.store(Transition(agent_obs, obs, action, reward, next_agent_obs, next_obs, terminated))
            t2 = clock()
            agent.update()
            if times is not None:
                times.update_s += clock() - t2
        if times is not None:
            times.env_s += t1 - t0
        obs, agent_obs = next_obs, next_agent_obs
        total, length = total + reward, length + 1
        min_horizontal = min(min_horizontal, info["horizontal_distance_m"])
        done = terminated or truncated
    return {
        "return": total,
        "success": bool(info["is_success"]),
        "collision": bool(info["collision"]),
        "min_horizontal_distance_m": min_horizontal,
        "final_horizontal_distance_m": info["horizontal_distance_m"],
        "final_height_m": info["height_m"],
        "final_angle_deg": info["angle_deg"],
        "length": length,
    }


def evaluate(env, agent, multi_agent: bool, targets: np.ndarray, seed: int) -> dict[str, float]:
    """Means over the fixed targets of the deterministic policy's episodes."""
    rows = [run_episode(env, agent, multi_agent, False, {"seed": seed + i, "options": {"target_xy": xy}}) for i, xy in enumerate(targets)]
    frame = pd.DataFrame(rows)
    out = {k: float(frame[k].mean()) for k in ("return", "min_horizontal_distance_m", "final_horizontal_distance_m", "final_height_m", "final_angle_deg", "length")}
    out.update(success_rate=float(frame["success"].mean()), collision_rate=float(frame["collision"].mean()))
    return out


def _git_commit() -> str:
    """HEAD of the checkout the code runs from, with '-dirty' when its code or configs differ from HEAD."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], capture_output=True, text=True, cwd=Path(__file__).resolve().parents[1], timeout=10).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD") or "unknown"
        code = ("envs", "algorithms", "harness", "configs", "pyproject.toml")
        return commit + ("-dirty" if git("status", "--porcelain", "--untracked-files=no", "--", *code) else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# The commit of the code this process imported: a long-lived worker that outlives a commit keeps running
# the code it loaded, so the commit is read once, at import, rather than at each trial's start.
CODE_COMMIT = _git_commit()


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo): float32 kernels, and so trajectories, differ between CPU kinds."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _versions() -> dict[str, str]:
    return {name: importlib.metadata.version(name) for name in DEPENDENCIES}


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def run_trial(algo: str, seed: int, config: RunConfig, run_dir: Path, progress: Callable[[int], None] | None = None) -> str:
    """Trains and evaluates one trial into ``run_dir``, resuming from its checkpoint.

    Returns 'complete', 'skipped' (already complete) or 'busy' (another process is training it right now).
    """
    run_dir = Path(run_dir)
    with claim_trial(run_dir) as claimed:
        if not claimed:
            return "busy"
        if is_complete(run_dir):
            if RunConfig.from_dict(read_json(run_dir / "meta.json")["config"]) != config:
                raise ValueError(f"{run_dir} holds a complete trial of another configuration; use another --root or delete it")
            return "skipped"
        return _train(algo, seed, config, run_dir, progress)


def _train(algo: str, seed: int, config: RunConfig, run_dir: Path, progress: Callable[[int], None] | None) -> str:
    """The body of :func:`run_trial`, run while holding the trial's lock."""
    torch.set_num_threads(config.train.torch_threads)
    torch.manual_seed(seed)
    train = config.train
    env = UR5SuctionEnv(config.env)
    agent, multi_agent = build_agent(algo, env, config, seed)
    targets = evaluation_targets(env, train.eval_episodes, train.eval_seed)
    episodes: list[dict] = []
    evals: list[dict] = []
    start_episode, wall_offset, times, started_at, commit = 0, 0.0, EpisodeTimes(), _now(), CODE_COMMIT

    checkpoint_path = run_dir / "checkpoint.pt"
    if checkpoint_path.exists():
        saved = torch.load(checkpoint_path, weights_only=False)
        if saved["config"] != config.to_dict() or saved["algo"] != algo or saved["seed"] != seed:
            raise ValueError(f"{checkpoint_path} was written with another configuration; delete it to restart the trial")
        agent.load_state_dict(saved["agent"])
        episodes, evals, start_episode = saved["episodes"], saved["evals"], saved["next_episode"]
        wall_offset, times, started_at = saved["wall_time_s"], EpisodeTimes(**saved["times"]), saved["started_at"]
        commit = saved.get("git_commit", "unknown")

    def record_evaluation(episode: int) -> None:
        evals.append({"episode": episode, "env_steps": agent.env_steps, **evaluate(env, agent, multi_agent, targets, train.eval_seed)})

    clock_start = time.perf_counter()
    if start_episode == 0:
        record_evaluation(0)
    for episode in range(start_episode, train.episodes):
        row = run_episode(env, agent, multi_agent, True, {"seed": episode_seed(seed, episode)}, times)
        wall = wall_offset + time.perf_counter() - clock_start
        episodes.append({"episode": episode + 1, "env_steps": agent.env_steps, "updates": agent.updates, **row, "wall_time_s": wall})
        done_episodes = episode + 1
        if done_episodes % train.eval_every == 0 or done_episodes == train.episodes:
            record_evaluation(done_episodes)
        if progress is not None:
            progress(done_episodes)
        if done_episodes % train.checkpoint_every == 0 and done_episodes < train.episodes:
            write_torch(checkpoint_path, {
                "algo": algo, "seed": seed, "config": config.to_dict(), "agent": agent.state_dict(),
                "episodes": episodes, "evals": evals, "next_episode": done_episodes,
                "wall_time_s": wall_offset + time.perf_counter() - clock_start, "times": vars(times), "started_at": started_at,
                "git_commit": commit,
            })
            write_json(run_dir / "progress.json", {"episodes": done_episodes, "of": train.episodes})

    wall_time = wall_offset + time.perf_counter() - clock_start
    write_table(run_dir / "episodes.parquet", pd.DataFrame(episodes, columns=EPISODE_COLUMNS))
    write_table(run_dir / "evals.parquet", pd.DataFrame(evals, columns=EVAL_COLUMNS))
    write_torch(run_dir / "policy.pt", agent.policy_state_dict())
    write_json(run_dir / "meta.json", {
        "algo": algo, "seed": seed, "profile": config.profile, "config": config.to_dict(),
        "versions": _versions(), "git_commit": commit, "host": platform.node(), "cpu": cpu_model(),
        "torch_threads": torch.get_num_threads(), "started_at": started_at, "finished_at": _now(),
        "wall_time_s": wall_time, "env_time_s": times.env_s, "update_time_s": times.update_s,
        "env_steps": agent.env_steps, "updates": agent.updates, "status": "complete",
    })
    checkpoint_path.unlink(missing_ok=True)
    (run_dir / "progress.json").unlink(missing_ok=True)
    env.close()
    return "complete"


def trial_progress(run_dir: Path) -> int:
    """Episodes a trial has finished, from its files (for progress bars across processes)."""
    if is_complete(run_dir):
        meta = read_json(run_dir / "meta.json")
        return int(meta["config"]["train"]["episodes"])
    progress = read_json(run_dir / "progress.json")
    return int(progress["episodes"]) if progress else 0
