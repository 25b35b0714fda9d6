"""One trial = (algorithm, seed, profile): train, evaluate on the fixed targets, record, checkpoint, resume.

The trial only writes files (see :mod:`harness.store`); a sweep schedules trials and analysis reads files.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from envs import UR5SuctionEnv

from ..config import RunConfig
from ..store import (
    DIAGNOSTIC_INDEX,
    EPISODE_COLUMNS,
    EVAL_COLUMNS,
    EVAL_TARGET_COLUMNS,
    LIVE_TABLES,
    StoreError,
    claim_trial,
    is_complete,
    read_json,
    read_progress,
    tidy,
    verify_trial,
    write_json,
    write_manifest,
    write_table,
    write_torch,
)
from . import provenance
from .agents import build_agent, entrant_id, is_entry_point
from .checkpoint import load_checkpoint_file, save_checkpoint_file
from .rollout import (
    Diagnostics,
    EpisodeTimes,
    episode_seed,
    evaluate_per_target,
    evaluation_targets,
    run_episode,
    summarize_evaluation,
)

PROGRESS_EVERY_S = 5.0  # how often a running trial rewrites progress.json
RECENT_EPISODES = 100  # the training episodes progress.json's recent success and distance average over


def run_trial(algo: str, seed: int, config: RunConfig, run_dir: Path, progress: Callable[[int], None] | None = None) -> str:
    """Trains and evaluates one trial into ``run_dir``, resuming from its checkpoint. ``algo`` is a registered id,
    a reference (``random``, ``scripted_ik``) or an outside learner's ``package.module:factory``.

    Returns 'complete', 'skipped' (already complete) or 'busy' (another process is training it right now).
    """
    run_dir = Path(run_dir)
    with claim_trial(run_dir) as claimed:
        if not claimed:
            return "busy"
        if is_complete(run_dir):
            if RunConfig.from_dict(verify_trial(run_dir)["config"]) != config:
                raise ValueError(f"{run_dir} holds a complete trial of another configuration; use another --root or delete it")
            return "skipped"
        return _train(algo, seed, config, run_dir, progress)


@dataclass
class Progress:
    """Everything of a trial in progress besides the agent: its rows so far and its clock (saved in a checkpoint)."""

    episodes: list[dict] = field(default_factory=list)
    evals: list[dict] = field(default_factory=list)
    next_episode: int = 0
    wall_time_s: float = 0.0
    times: EpisodeTimes = field(default_factory=EpisodeTimes)
    started_at: str = field(default_factory=provenance.now)
    git_commit: str = field(default_factory=provenance.code_commit)
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    eval_targets: list[dict] | None = field(default_factory=list)
    """Each evaluation per target; None for a trial resumed from a checkpoint that predates them (it records none)."""


def save_checkpoint(path: Path, algo: str, seed: int, config: RunConfig, agent: Any, progress: Progress) -> None:
    """The full state of a trial in progress (learner, replay, RNG, rows), to resume it after a kill."""
    save_checkpoint_file(
        path,
        {
            "algo": algo,
            "seed": seed,
            "config": config.to_dict(),
            "agent": agent.state_dict(),
            "episodes": progress.episodes,
            "evals": progress.evals,
            "next_episode": progress.next_episode,
            "wall_time_s": progress.wall_time_s,
            "times": vars(progress.times),
            "started_at": progress.started_at,
            "git_commit": progress.git_commit,
            "diagnostics": vars(progress.diagnostics),
            "eval_targets": progress.eval_targets,
        },
    )


def resume(path: Path, algo: str, seed: int, config: RunConfig, agent: Any) -> Progress:
    """Loads the checkpoint at ``path`` into ``agent`` and returns the trial's progress; a fresh start without one."""
    if not path.exists():
        return Progress()
    saved = load_checkpoint_file(path)
    if saved["config"] != config.to_dict() or saved["algo"] != algo or saved["seed"] != seed:
        raise ValueError(f"{path} was written with another configuration; delete it to restart the trial")
    agent.load_state_dict(saved["agent"])
    return Progress(
        saved["episodes"],
        saved["evals"],
        saved["next_episode"],
        saved["wall_time_s"],
        EpisodeTimes(**saved["times"]),
        saved["started_at"],
        saved.get("git_commit", "unknown"),
        Diagnostics(**saved.get("diagnostics", {})),  # checkpoints written before diagnostics were recorded have none
        saved.get("eval_targets"),
    )


def _train(algo: str, seed: int, config: RunConfig, run_dir: Path, report: Callable[[int], None] | None) -> str:
    """The body of :func:`run_trial`, run while holding the trial's lock; the env is closed on every path."""
    torch.set_num_threads(config.train.torch_threads)
    torch.manual_seed(seed)
    env = UR5SuctionEnv(config.env)
    try:
        return _train_in(env, algo, seed, config, run_dir, report)
    finally:
        env.close()


def _train_in(
    env: UR5SuctionEnv, algo: str, seed: int, config: RunConfig, run_dir: Path, report: Callable[[int], None] | None
) -> str:
    train = config.train
    agent, multi_agent = build_agent(algo, env, config, seed)
    stored_as = entrant_id(algo)
    targets = evaluation_targets(env, train.eval_episodes, train.eval_seed)
    checkpoint_path = run_dir / "checkpoint.pt"
    progress = resume(checkpoint_path, algo, seed, config, agent)
    wall_offset = progress.wall_time_s

    def record_evaluation(episode: int) -> None:
        per_target = evaluate_per_target(env, agent, multi_agent, targets, train.eval_seed)
        progress.evals.append({"episode": episode, "env_steps": agent.env_steps, **summarize_evaluation(per_target)})
        if progress.eval_targets is not None:
            progress.eval_targets += [{"episode": episode, "env_steps": agent.env_steps, **row} for row in per_target]
        progress.diagnostics.close_interval(episode, agent.env_steps, agent.updates)

    clock_start = time.perf_counter()
    start_episode, last_report = progress.next_episode, clock_start
    if progress.next_episode == 0:
        record_evaluation(0)
    for episode in range(progress.next_episode, train.episodes):
        reset = {"seed": episode_seed(seed, episode)}
        row = run_episode(env, agent, multi_agent, True, reset, progress.times, progress.diagnostics.add)
        wall = wall_offset + time.perf_counter() - clock_start
        progress.episodes.append(
            {"episode": episode + 1, "env_steps": agent.env_steps, "updates": agent.updates, **row, "wall_time_s": wall}
        )
        done_episodes = episode + 1
        if done_episodes % train.eval_every == 0 or done_episodes == train.episodes:
            record_evaluation(done_episodes)
        if report is not None:
            report(done_episodes)
        checkpoint = done_episodes % train.checkpoint_every == 0 and done_episodes < train.episodes
        if checkpoint:
            progress.next_episode, progress.wall_time_s = done_episodes, wall_offset + time.perf_counter() - clock_start
            save_checkpoint(checkpoint_path, algo, seed, config, agent, progress)
            live = {"episodes": (progress.episodes, EPISODE_COLUMNS), "evals": (progress.evals, EVAL_COLUMNS)}
            for table, (rows, columns) in live.items():
                write_table(run_dir / f"{table}.live.parquet", tidy(rows, columns, config.profile, stored_as, seed))
        if checkpoint or time.perf_counter() - last_report >= PROGRESS_EVERY_S:
            last_report = time.perf_counter()
            rate = (last_report - clock_start) / (done_episodes - start_episode)
            write_json(run_dir / "progress.json", progress_summary(progress, train.episodes, rate))

    wall_time = wall_offset + time.perf_counter() - clock_start
    times = progress.times
    tables = {
        "episodes": (progress.episodes, EPISODE_COLUMNS),
        "evals": (progress.evals, EVAL_COLUMNS),
        "diagnostics": (progress.diagnostics.rows, diagnostic_columns(progress)),
    }
    if progress.eval_targets is not None:
        tables["eval_targets"] = (progress.eval_targets, EVAL_TARGET_COLUMNS)
    for table, (rows, columns) in tables.items():
        write_table(run_dir / f"{table}.parquet", tidy(rows, columns, config.profile, stored_as, seed))
    write_torch(run_dir / "policy.pt", agent.policy_state_dict())
    write_json(
        run_dir / "meta.json",
        {
            "algo": stored_as,
            **({"entry_point": algo} if is_entry_point(algo) else {}),
            "seed": seed,
            "profile": config.profile,
            "config": config.to_dict(),
            "versions": provenance.versions(),
            "git_commit": progress.git_commit,
            "host": platform.node(),
            "cpu": provenance.cpu_model(),
            "torch_threads": torch.get_num_threads(),
            "started_at": progress.started_at,
            "finished_at": provenance.now(),
            "wall_time_s": wall_time,
            "env_time_s": times.env_s,
            "update_time_s": times.update_s,
            "env_steps": agent.env_steps,
            "updates": agent.updates,
            "status": "complete",
        },
    )
    write_manifest(run_dir)  # last: from here on the trial is complete
    for leftover in ("checkpoint.pt", "progress.json", *(f"{table}.live.parquet" for table in LIVE_TABLES)):
        (run_dir / leftover).unlink(missing_ok=True)
    return "complete"


def progress_summary(progress: Progress, episodes: int, seconds_per_episode: float) -> dict[str, Any]:
    """What ``progress.json`` says of a running trial: episodes done, the mean success and minimum distance of the
    last :data:`RECENT_EPISODES` training episodes, the last evaluation's success rate and the ETA in seconds."""
    recent = progress.episodes[-RECENT_EPISODES:]
    done = len(progress.episodes)
    return {
        "episodes": done,
        "of": episodes,
        "recent_success": sum(bool(row["success"]) for row in recent) / len(recent),
        "recent_min_distance_m": sum(row["min_horizontal_distance_m"] for row in recent) / len(recent),
        "eval_success_rate": progress.evals[-1]["success_rate"],
        "eta_s": round(seconds_per_episode * (episodes - done), 1),
    }


def diagnostic_columns(progress: Progress) -> list[str]:
    """The diagnostics table's columns: the interval's end, then whatever this learner's updates report, sorted
    (a reference policy reports nothing: an empty table with the interval columns)."""
    reported = sorted({key for row in progress.diagnostics.rows for key in row} - set(DIAGNOSTIC_INDEX))
    return [*DIAGNOSTIC_INDEX, *reported]


def trial_progress(run_dir: Path) -> int:
    """Episodes a trial has finished, from its files (for progress bars across processes); 0 for a folder it cannot
    read (the trial itself reports that)."""
    try:
        if is_complete(run_dir):
            return int(read_json(run_dir / "meta.json")["config"]["train"]["episodes"])
    except (StoreError, KeyError, TypeError, ValueError):
        return 0
    progress = read_progress(run_dir)
    return progress["episodes"] if progress else 0
