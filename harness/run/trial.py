"""One trial = (algorithm, seed, profile): its state while it trains (:class:`Progress`), its checkpoint, and the
files it leaves (see :mod:`harness.store`). :mod:`harness.run.group` trains trials - alone or several seeds at
once; a sweep schedules them and analysis reads their files.
"""

from __future__ import annotations

import math
import numbers
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ..cast import LEARNERS
from ..config import RunConfig
from ..cpukind import cpu_kind, cpu_model
from ..store import (
    DIAGNOSTIC_INDEX,
    EPISODE_COLUMNS,
    EVAL_COLUMNS,
    EVAL_TARGET_COLUMNS,
    LIVE_TABLES,
    STARTED,
    StoreError,
    is_complete,
    read_json,
    read_progress,
    tidy,
    write_json,
    write_manifest,
    write_table,
    write_torch,
)
from . import compiled, provenance
from .agents import entrant_id, is_entry_point
from .checkpoint import load_checkpoint_file, save_checkpoint_file, size_cap
from .rollout import (
    Diagnostics,
    EpisodeTimes,
)

PROGRESS_EVERY_S = 5.0  # how often a running trial rewrites progress.json
RECENT_EPISODES = 100  # the training episodes progress.json's recent success and distance average over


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


def save_checkpoint(
    path: Path, algo: str, seed: int, config: RunConfig, agent: Any, progress: Progress, partial: dict | None = None
) -> None:
    """The full state of a trial in progress (learner, replay, RNG, rows), to resume it after a kill; ``partial``: the
    reset and the actions so far of the episode it is in (a group checkpoints its seeds mid-episode)."""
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
            "partial_episode": partial,
        },
    )


def resume(path: Path, algo: str, seed: int, config: RunConfig, agent: Any) -> tuple[Progress, dict | None]:
    """Loads the checkpoint at ``path`` into ``agent``; returns the trial's progress and its unfinished episode (None
    when it was saved between episodes), or a fresh start without a checkpoint."""
    if not path.exists():
        return Progress(), None
    saved = load_checkpoint_file(path, size_cap(config, outside=algo not in LEARNERS))
    if saved["config"] != config.to_dict() or saved["algo"] != algo or saved["seed"] != seed:
        raise ValueError(f"{path} was written with another configuration; delete it to restart the trial")
    agent.load_state_dict(saved["agent"])
    progress = Progress(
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
    return progress, saved.get("partial_episode")


def trial_clock_s(run_dir: Path) -> float:
    """Seconds a seed's folder says its training has taken so far, every earlier (killed) run of it included: its
    meta.json's once it finished, its checkpoint's while it can resume, else 0 (it starts afresh)."""
    run_dir = Path(run_dir)
    if is_complete(run_dir):
        return float(read_json(run_dir / "meta.json")["wall_time_s"])
    checkpoint = run_dir / "checkpoint.pt"
    return float(load_checkpoint_file(checkpoint)["wall_time_s"]) if checkpoint.exists() else 0.0


def write_live_rows(run_dir: Path, algo: str, seed: int, config: RunConfig, progress: Progress) -> None:
    """A running trial's rows so far as ``<table>.live.parquet`` (rewritten at each checkpoint, removed at the end)."""
    live = {"episodes": (progress.episodes, EPISODE_COLUMNS), "evals": (progress.evals, EVAL_COLUMNS)}
    for table, (rows, columns) in live.items():
        write_table(run_dir / f"{table}.live.parquet", tidy(rows, columns, config.profile, entrant_id(algo), seed))


def write_results(
    run_dir: Path,
    algo: str,
    seed: int,
    config: RunConfig,
    agent: Any,
    progress: Progress,
    wall_time: float,
    group: tuple[int, ...] | None = None,
    diverged: str | None = None,
) -> None:
    """A finished trial's folder: its tables, final policy, meta.json (``group``: the seeds trained in its process,
    recorded as ``stack`` and ``stack_seeds``) and, last, its manifest; then its checkpoint and progress files go.

    ``diverged`` (the learner's :class:`~algorithms.learner.DivergenceError`): the trial stopped there and is written
    as it stood, status 'diverged', without a policy (its parameters are no longer finite) and with only its finite
    rows (an evaluation or episode run between the step that broke the networks and the check that saw it is not),
    so that a reader counts it at its last finite evaluation."""
    stored_as = entrant_id(algo)
    episodes, evals, targets = progress.episodes, progress.evals, progress.eval_targets
    if diverged is not None:
        episodes, evals = _finite(episodes), _finite(evals)
        kept = {row["episode"] for row in evals}
        targets = None if targets is None else [row for row in targets if row["episode"] in kept]
    tables = {
        "episodes": (episodes, EPISODE_COLUMNS),
        "evals": (evals, EVAL_COLUMNS),
        "diagnostics": (progress.diagnostics.rows, diagnostic_columns(progress)),
    }
    if targets is not None:
        tables["eval_targets"] = (targets, EVAL_TARGET_COLUMNS)
    for table, (rows, columns) in tables.items():
        write_table(run_dir / f"{table}.parquet", tidy(rows, columns, config.profile, stored_as, seed))
    if diverged is None:
        write_torch(run_dir / "policy.pt", agent.policy_state_dict())
    times = progress.times
    write_json(
        run_dir / "meta.json",
        {
            "algo": stored_as,
            **({"entry_point": algo} if is_entry_point(algo) else {}),
            **({"label": agent.label} if is_entry_point(algo) and isinstance(getattr(agent, "label", None), str) else {}),
            "seed": seed,
            "profile": config.profile,
            "config": config.to_dict(),
            "versions": provenance.versions(),
            "git_commit": progress.git_commit,
            "host": platform.node(),
            "cpu": cpu_model(),
            "cpu_kind": cpu_kind(),
            "torch_threads": torch.get_num_threads(),
            **compiled.provenance(config),
            "stack": len(group) if group else 1,
            "stack_seeds": list(group or (seed,)),
            "started_at": progress.started_at,
            "finished_at": provenance.now(),
            "wall_time_s": wall_time,
            "env_time_s": times.env_s,
            "update_time_s": times.update_s,
            "env_steps": agent.env_steps,
            "updates": agent.updates,
            "status": "complete" if diverged is None else "diverged",
            **({"diverged": diverged} if diverged is not None else {}),
        },
    )
    write_manifest(run_dir)  # last: from here on the trial is complete
    for leftover in ("checkpoint.pt", "progress.json", STARTED, *(f"{table}.live.parquet" for table in LIVE_TABLES)):
        (run_dir / leftover).unlink(missing_ok=True)


def _finite(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows whose every number is finite."""
    return [row for row in rows if all(math.isfinite(v) for v in row.values() if isinstance(v, numbers.Real))]


def progress_summary(progress: Progress, episodes: int, seconds_per_episode: float) -> dict[str, Any]:
    """What ``progress.json`` says of a running trial: episodes done, the mean success and minimum distance of the
    last :data:`RECENT_EPISODES` training episodes, the last evaluation's success rate and the ETA in seconds."""
    recent = progress.episodes[-RECENT_EPISODES:]
    done = len(progress.episodes)
    return {
        "episodes": done,
        "of": episodes,
        "recent_success": sum(bool(row["success"]) for row in recent) / len(recent) if recent else None,
        "recent_min_distance_m": sum(row["min_horizontal_distance_m"] for row in recent) / len(recent) if recent else None,
        "eval_success_rate": progress.evals[-1]["success_rate"] if progress.evals else None,
        "eta_s": round(seconds_per_episode * (episodes - done), 1) if done else None,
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
