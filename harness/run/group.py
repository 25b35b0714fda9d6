"""A trial group: several seeds of one (profile, algorithm) trained in one process, in lockstep.

Each seed keeps everything of its own - env, learner (replay, optimizers, random streams), evaluation targets,
rows, trial folder and checkpoint - and steps its env once per tick, starting its next episode when one ends; the
learners' networks run as one stack (:func:`algorithms.learner.act_together`, :func:`algorithms.learner.update_together`),
which shares the per-call cost of small matrix products K ways. A seed's results do not depend on its group-mates:
a seed trained in a group equals it trained alone, bit for bit (tests/test_group.py), and alone is a group of one.

Because every seed steps each tick, the seeds of a group always have the same number of env steps, so their
updates fall due together. A group checkpoints all its seeds at the same tick, each into its own trial folder,
with the reset and the actions of its unfinished episode (the env is deterministic: resuming replays them). A seed
that finishes writes its trial folder and leaves the group.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algorithms import DivergenceError, OffPolicyLearner, Transition
from algorithms.learner import act_together, update_together
from envs import UR5SuctionEnv
from envs.parallel import agent_observations
from envs.rollout import Episode

from ..config import RunConfig
from ..store import STARTED, claim_trial, is_complete, read_json, verify_trial, write_json
from . import compiled
from .agents import build_agent
from .rollout import episode_seed, evaluate_per_target, evaluation_targets, summarize_evaluation
from .trial import PROGRESS_EVERY_S, Progress, progress_summary, resume, save_checkpoint, write_live_rows, write_results

# progress(seed, episodes done) after each of a seed's training episodes
Report = Callable[[int, int], None]
# on_evaluation(seed, every evaluation of that seed so far) after each of its evaluations; it may raise to stop the group
OnEvaluation = Callable[[int, list[dict[str, Any]]], None]


class SeedDiverged(DivergenceError):
    """One seed of a group diverged and was written as a diverged trial; its group-mates go on without it."""

    def __init__(self, seed: int, error: DivergenceError) -> None:
        super().__init__(f"seed {seed}: {error}")
        self.seed = seed


@dataclass(eq=False)  # a member is itself: compared by identity, never field by field
class Member:
    """One seed of a group: its env, agent, fixed evaluation targets, progress and the episode it is in."""

    seed: int
    run_dir: Path
    env: UR5SuctionEnv
    agent: Any
    multi_agent: bool
    targets: np.ndarray
    progress: Progress
    episode: Episode | None = None
    views: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def view(self, obs: np.ndarray) -> np.ndarray:
        """The agent's view of a global observation (per-joint for multi-agent learners), computed once a step: the
        last two observations' views are kept (a step stores the current and the next one, then acts on the next)."""
        if not self.multi_agent:
            return obs
        for seen, view in self.views:
            if seen is obs:
                return view
        view = agent_observations(obs, self.env.action_space.shape[0])
        self.views = [(obs, view), *self.views[:1]]
        return view

    @property
    def episodes_done(self) -> int:
        return len(self.progress.episodes)


def run_trial(algo: str, seed: int, config: RunConfig, run_dir: Path, progress: Callable[[int], None] | None = None) -> str:
    """Trains and evaluates one trial into ``run_dir`` (a group of one), resuming from its checkpoint. ``algo`` is a
    registered id, a reference (``random``, ``scripted_ik``) or an outside learner's ``package.module:factory``.

    Returns 'complete', 'skipped' (already complete) or 'busy' (another process is training it right now).
    """
    report = None if progress is None else (lambda _, done: progress(done))
    return run_group(algo, [seed], config, [Path(run_dir)], report)[seed]


def run_group(
    algo: str,
    seeds: list[int],
    config: RunConfig,
    run_dirs: list[Path],
    report: Report | None = None,
    on_evaluation: OnEvaluation | None = None,
    drop_diverged: bool = False,
    until: int | None = None,
) -> dict[int, str]:
    """Trains the seeds of one algorithm as a group (see the module's text), each into its folder; returns each
    seed's status: 'complete', 'skipped' (already finished: only the others train), 'busy' (another process is
    training it), 'paused' (stopped at ``until``) or, with ``drop_diverged``, 'diverged'. A complete trial of another
    configuration in a folder is refused. ``on_evaluation`` sees each evaluation as it is made (a tuning study prunes
    from it). ``until`` (a multiple of the checkpoint interval, below the budget): the group stops at the checkpoint
    at which its slowest seed has trained that many episodes, every seed resumable from there (a rung of a
    successive-halving search; the trial is the full budget's, so resuming it later is training it uninterrupted).

    A learner that diverges (:class:`~algorithms.learner.DivergenceError`) stops the group; with ``drop_diverged``
    (a sweep) its seed is written as a diverged trial and the others resume from their last checkpoint without it,
    to the results they would have had anyway (a seed's results do not depend on its group-mates)."""
    if until is not None and (until % config.train.checkpoint_every or not 0 < until < config.train.episodes):
        raise ValueError(
            f"until={until}: a multiple of train.checkpoint_every ({config.train.checkpoint_every}) below the budget"
        )
    statuses: dict[int, str] = {}
    with contextlib.ExitStack() as locks:
        todo = []
        for seed, run_dir in zip(seeds, run_dirs):
            if not locks.enter_context(claim_trial(Path(run_dir))):
                statuses[seed] = "busy"
            elif is_complete(run_dir):
                if RunConfig.from_dict(verify_trial(run_dir)["config"]) != config:
                    raise ValueError(
                        f"{run_dir} holds a complete trial of another configuration; use another --root or delete it"
                    )
                statuses[seed] = "skipped"
            else:
                started = read_json(Path(run_dir) / STARTED)
                if started is not None and RunConfig.from_dict(started) != config:
                    raise ValueError(f"{run_dir} holds a started trial of another configuration; use another --root or delete it")
                write_json(Path(run_dir) / STARTED, config.to_dict())
                todo.append((seed, Path(run_dir)))
        while todo:
            try:
                seeds_left, dirs_left = [s for s, _ in todo], [d for _, d in todo]
                train_group(algo, seeds_left, config, dirs_left, report, on_evaluation, drop_diverged, until)
            except SeedDiverged as stopped:
                statuses[stopped.seed] = "diverged"
                todo = [(seed, run_dir) for seed, run_dir in todo if seed != stopped.seed]
                continue
            statuses.update({seed: "complete" if is_complete(run_dir) else "paused" for seed, run_dir in todo})
            todo = []
    return {seed: statuses[seed] for seed in seeds}


def train_group(
    algo: str,
    seeds: list[int],
    config: RunConfig,
    run_dirs: list[Path],
    report: Report | None = None,
    on_evaluation: OnEvaluation | None = None,
    drop_diverged: bool = False,
    until: int | None = None,
) -> None:
    """Trains the seeds (each into its folder, each resumed from its checkpoint if it has one) to completion (or to
    ``until``: :func:`run_group`). Seeds
    whose checkpoints are at different env steps (a kill between two of a group's checkpoint writes) cannot share
    updates: they train as separate groups, one after the other. With ``drop_diverged``, a seed that diverges is
    written as a diverged trial and :class:`SeedDiverged` raised (:func:`run_group`)."""
    torch.set_num_threads(config.train.torch_threads)
    compiled.prepare(config)
    members = []
    try:
        for seed, run_dir in zip(seeds, run_dirs):
            torch.manual_seed(seed)
            env = UR5SuctionEnv(config.env)
            members.append(_member(env, algo, seed, config, Path(run_dir)))
        by_steps: dict[int, list[Member]] = {}
        for member in members:
            by_steps.setdefault(member.agent.env_steps, []).append(member)
        for group in by_steps.values():
            _train(group, algo, config, report, on_evaluation, drop_diverged, until)
    finally:
        for member in members:
            member.env.close()


def _member(env: UR5SuctionEnv, algo: str, seed: int, config: RunConfig, run_dir: Path) -> Member:
    """A seed ready to train: agent built (as alone), evaluation targets drawn, progress resumed from its checkpoint."""
    agent, multi_agent = build_agent(algo, env, config, seed)
    targets = evaluation_targets(env, config.train.eval_episodes, config.train.eval_seed)
    progress, partial = resume(run_dir / "checkpoint.pt", algo, seed, config, agent)
    member = Member(seed, run_dir, env, agent, multi_agent, targets, progress)
    if partial is not None:  # resumed mid-episode: rebuild the episode from its reset and actions
        member.episode = Episode.replay(env, partial["reset"], partial["actions"])
    return member


def _evaluate(member: Member, episode: int, eval_seed: int, on_evaluation: OnEvaluation | None) -> None:
    agent, progress = member.agent, member.progress
    per_target = evaluate_per_target(member.env, agent, member.multi_agent, member.targets, eval_seed)
    progress.evals.append({"episode": episode, "env_steps": agent.env_steps, **summarize_evaluation(per_target)})
    if progress.eval_targets is not None:
        progress.eval_targets += [{"episode": episode, "env_steps": agent.env_steps, **row} for row in per_target]
    progress.diagnostics.close_interval(episode, agent.env_steps, agent.updates)
    if on_evaluation is not None:
        on_evaluation(member.seed, list(progress.evals))


def _act(members: list[Member], stacked: bool) -> list[np.ndarray]:
    """Each seed's exploring action for its current observation; ``stacked`` (all are this project's learners):
    their actors run as one stack."""
    n = members[0].env.action_space.shape[0]
    views = [m.view(m.episode.obs) for m in members]
    if stacked:
        actions = act_together([m.agent for m in members], views, explore=True)
    else:  # references and outside learners act one by one
        actions = [m.agent.act(view, True) for m, view in zip(members, views)]
    return [np.asarray(a).reshape(n) for a in actions]


def _update(members: list[Member], stacked: bool) -> list[dict[str, float]]:
    """Each seed's update after its env step, on the learners' own schedule: with ``stacked``, their updates as one
    stack (:func:`algorithms.learner.update_together`); else each agent's own ``update``."""
    agents = [m.agent for m in members]
    if stacked:
        return update_together(agents)
    diagnostics = []
    for i, agent in enumerate(agents):
        try:
            diagnostics.append(agent.update())
        except DivergenceError as error:
            error.learner = i
            raise
    return diagnostics


def _train(
    members: list[Member],
    algo: str,
    config: RunConfig,
    report: Report | None,
    on_evaluation: OnEvaluation | None,
    drop_diverged: bool = False,
    until: int | None = None,
) -> None:
    """The lockstep loop over the group's unfinished seeds, until every one has written its trial folder (or, with
    ``until``, until the checkpoint at which the slowest has trained ``until`` episodes)."""
    train = config.train
    if until is not None and min(m.episodes_done for m in members) >= until:
        return  # resumed from the checkpoint at ``until`` itself: nothing to train
    group = tuple(m.seed for m in members)
    stacked = all(isinstance(m.agent, OffPolicyLearner) for m in members)  # once: what acts does not change
    offsets = {m.seed: m.progress.wall_time_s for m in members}
    clock_start = last_report = time.perf_counter()
    starts = {m.seed: m.episodes_done for m in members}
    for member in members:
        if member.episodes_done == 0 and not member.progress.evals:
            _evaluate(member, 0, train.eval_seed, on_evaluation)
        if member.episode is None:
            member.episode = Episode(member.env, {"seed": episode_seed(member.seed, member.episodes_done)})
    running = [m for m in members if m.episodes_done < train.episodes]
    every = train.checkpoint_every  # the group checkpoints each time its slowest seed completes another `every` episodes
    next_checkpoint = (min(m.episodes_done for m in running) // every + 1) * every if running else 0
    while running:
        actions = _act(running, stacked)
        for member, action in zip(running, actions):
            obs = member.episode.obs
            next_obs, reward, terminated, _, _ = member.episode.step(action, member.progress.times)
            stored = action.reshape(-1, 1) if member.multi_agent else action
            member.agent.store(Transition(member.view(obs), obs, stored, reward, member.view(next_obs), next_obs, terminated))
        start = time.perf_counter()
        try:
            diagnostics = _update(running, stacked)
        except DivergenceError as error:
            if not drop_diverged:
                raise
            member = running[error.learner]
            wall = offsets[member.seed] + time.perf_counter() - clock_start
            progress = member.progress
            write_results(member.run_dir, algo, member.seed, config, member.agent, progress, wall, group, diverged=str(error))
            raise SeedDiverged(member.seed, error) from error
        share = (time.perf_counter() - start) / len(running)  # a stacked update's time, shared by its seeds
        for member, values in zip(running, diagnostics):
            member.progress.times.update_s += share
            if values:
                member.progress.diagnostics.add(values)
        finished = []
        for member in running:
            if not member.episode.done:
                continue
            agent, progress = member.agent, member.progress
            wall = offsets[member.seed] + time.perf_counter() - clock_start
            progress.episodes.append(
                {
                    "episode": member.episodes_done + 1,
                    "env_steps": agent.env_steps,
                    "updates": agent.updates,
                    **member.episode.result(),
                    "wall_time_s": wall,
                }
            )
            done = member.episodes_done
            if done % train.eval_every == 0 or done == train.episodes:
                _evaluate(member, done, train.eval_seed, on_evaluation)
            if report is not None:
                report(member.seed, done)
            if done == train.episodes:
                write_results(member.run_dir, algo, member.seed, config, agent, progress, wall, group)
                finished.append(member)
            else:
                member.episode = Episode(member.env, {"seed": episode_seed(member.seed, done)})
        running = [m for m in running if m not in finished]
        slowest = min((m.episodes_done for m in running), default=0)
        checkpoint = bool(running) and slowest >= next_checkpoint
        if checkpoint:
            next_checkpoint = (slowest // every + 1) * every  # once, even when the slowest seed has just left
            for member in running:
                member.progress.next_episode = member.episodes_done
                member.progress.wall_time_s = offsets[member.seed] + time.perf_counter() - clock_start
                partial = {"reset": member.episode.reset, "actions": member.episode.actions}
                save_checkpoint(
                    member.run_dir / "checkpoint.pt", algo, member.seed, config, member.agent, member.progress, partial
                )
                write_live_rows(member.run_dir, algo, member.seed, config, member.progress)
            if until is not None and slowest >= until:
                return
        if checkpoint or (running and time.perf_counter() - last_report >= PROGRESS_EVERY_S):
            last_report = time.perf_counter()
            for member in running:
                rate = (last_report - clock_start) / max(1, member.episodes_done - starts[member.seed])
                write_json(member.run_dir / "progress.json", progress_summary(member.progress, train.episodes, rate))
