"""Sweeps: plan the (algorithm, seed) trials of a profile, group them (``--stack K`` seeds of one algorithm per
process), run the groups in parallel with joblib, report failures.

``backend='loky'`` runs trials in local processes; ``backend='dask'`` sends them to a Dask distributed
cluster through joblib's Dask backend. Finished trials are skipped and unfinished ones resume from their
checkpoints, so rerunning a sweep continues it.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import traceback
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

from joblib import Parallel, delayed, parallel_config
from joblib.externals.loky.process_executor import TerminatedWorkerError
from tqdm import tqdm

from ..config import RunConfig
from ..store import claim_run_name, is_complete, read_progress, trial_dir
from .agents import entrant_id
from .group import run_group
from .trial import trial_progress


@dataclass(frozen=True)
class TrialSpec:
    algo: str
    """A registered id, a reference, or an outside learner's ``package.module:factory``."""
    seed: int
    run_dir: Path


@dataclass
class SweepReport:
    """Outcome of a sweep: trial statuses and the tracebacks of failed trials."""

    statuses: dict[tuple[str, int], str] = field(default_factory=dict)
    failures: dict[tuple[str, int], str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failures

    def summary(self) -> str:
        """One line per status that occurred, naming its trials."""
        by_status: dict[str, list[str]] = {}
        for (algo, seed), status in sorted(self.statuses.items()):
            by_status.setdefault(status, []).append(f"{algo} seed {seed}")
        return "\n".join(f"{status}: {', '.join(names)}" for status, names in sorted(by_status.items()))

    def count(self, status: str) -> int:
        return list(self.statuses.values()).count(status)

    def counts(self) -> str:
        """One line: how many trials ran, were already complete, busy elsewhere, diverged or failed."""
        n = self.count
        return (
            f"{len(self.statuses)} trial(s): {n('complete')} run, {n('skipped')} already complete, "
            f"{n('busy')} being trained by another process, {n('diverged')} diverged (written as they stood), "
            f"{n('failed')} failed"
        )


def plan(config: RunConfig, algos: list[str], seeds: list[int], root: Path) -> list[TrialSpec]:
    """Every (algorithm, seed) trial of the sweep, seed by seed (a sweep cut short has balanced seeds across algorithms)."""
    return [TrialSpec(a, s, trial_dir(root, config.profile, entrant_id(a), s)) for s in seeds for a in algos]


def stack_trials(trials: list[TrialSpec], stack: int) -> list[list[TrialSpec]]:
    """The sweep's trials in groups of up to ``stack`` seeds of one algorithm, each trained in one process
    (:mod:`harness.run.group`); complete trials go alone (they are only checked and skipped). Groups come in the
    order of their first seed, so a sweep cut short still has balanced seeds across algorithms."""
    if stack < 1:
        raise ValueError(f"--stack must be >= 1, got {stack}")
    groups: list[list[TrialSpec]] = []
    by_algo: dict[str, list[TrialSpec]] = {}
    for trial in trials:
        if is_complete(trial.run_dir):
            groups.append([trial])
        else:
            by_algo.setdefault(trial.algo, []).append(trial)
    for pending in by_algo.values():
        groups += [pending[i : i + stack] for i in range(0, len(pending), stack)]
    order = {(t.algo, t.seed): i for i, t in enumerate(trials)}
    return sorted(groups, key=lambda group: order[(group[0].algo, group[0].seed)])


def running_summary(trials: list[TrialSpec]) -> str:
    """One short entry per trial in progress, for the progress bar: its share done, the recent training success and
    minimum distance, and its ETA (``ddpg/4 35% succ 0.10 3.2cm eta 40m``)."""
    entries = []
    for t in trials:
        progress = read_progress(t.run_dir)
        if progress is None or progress.get("eta_s") is None:
            continue
        entries.append(
            f"{entrant_id(t.algo)}/{t.seed} {progress['episodes'] / progress['of']:.0%} succ {progress['recent_success']:.2f} "
            f"{100 * progress['recent_min_distance_m']:.1f}cm eta {progress['eta_s'] / 60:.0f}m"
        )
    return "; ".join(entries)


PR_SET_PDEATHSIG = 1  # prctl(2)


def _die_with_parent(parent_pid: int) -> None:
    """In a local worker process (Linux): ask the kernel for SIGTERM when the sweep that started it dies, so a killed
    sweep leaves no orphan training its queued trials; and stop at once if it has died already."""
    if os.getpid() == parent_pid or not sys.platform.startswith("linux"):
        return  # --jobs 1 runs trials in the sweep's own process
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:
        os._exit(1)


def _run_safely(
    group: list[TrialSpec], config: RunConfig, parent_pid: int | None = None
) -> list[tuple[TrialSpec, str, str | None]]:
    """Runs one group of trials in this worker; each trial's status, or the traceback that failed the group."""
    if parent_pid is not None:
        _die_with_parent(parent_pid)
    try:
        seeds, dirs = [t.seed for t in group], [t.run_dir for t in group]
        statuses = run_group(group[0].algo, seeds, config, dirs, drop_diverged=True)  # a diverged seed stops alone
        return [(t, statuses[t.seed], None) for t in group]
    except Exception:  # noqa: BLE001 - a failed group is reported, the sweep goes on
        error = traceback.format_exc()
        return [(t, "failed", error) for t in group]


SCHEDULER_TIMEOUT_S = 10
WORKER_DEATH_RETRIES = 1


class Stopped(KeyboardInterrupt):
    """The sweep was stopped by a signal (SIGTERM; Ctrl-C is a plain KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


def _interrupt(signum: int, frame: object) -> None:
    raise Stopped(signum)


def run_sweep(
    config: RunConfig,
    trials: list[TrialSpec],
    jobs: int = 2,
    backend: str = "loky",
    scheduler: str | None = None,
    show_progress: bool = True,
    stack: int = 1,
) -> SweepReport:
    """Runs the trials in groups of up to ``stack`` seeds (:func:`stack_trials`; each group is one task: ``jobs`` at a
    time locally, or on a Dask cluster) with a progress bar over episodes."""
    if backend not in ("loky", "dask"):
        raise ValueError(f"backend must be 'loky' or 'dask', got {backend!r}")
    if backend == "dask" and not scheduler:
        raise ValueError("the dask backend needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    for root in sorted({t.run_dir.parents[2] for t in trials}):  # before anything trains: one configuration per name
        claim_run_name(root, config.profile, config.to_dict())
    total = len(trials) * config.train.episodes
    bar = tqdm(total=total, unit="episode", disable=not show_progress, desc=f"{config.profile}: 0/{len(trials)} trials")
    stop = threading.Event()

    def poll() -> None:  # progress from the trials' files, so it works across processes and machines
        while not stop.wait(2.0):
            bar.n = sum(trial_progress(t.run_dir) for t in trials)
            bar.set_postfix_str(running_summary(trials), refresh=False)
            bar.refresh()

    poller = threading.Thread(target=poll, daemon=True)
    poller.start()
    report = SweepReport()
    client = None
    if backend == "dask":
        from dask.distributed import Client

        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError) as error:
            raise ValueError(f"no Dask scheduler answered at {scheduler} within {SCHEDULER_TIMEOUT_S} s ({error})") from None
    # `kill PID` (SIGTERM) then stops the workers too: joblib terminates them on KeyboardInterrupt, whereas a
    # plain SIGTERM leaves them training, orphaned, beside the next sweep (each trial's lock keeps that safe).
    previous = signal.signal(signal.SIGTERM, _interrupt) if threading.current_thread() is threading.main_thread() else None
    parent = os.getpid() if backend == "loky" else None
    pending, done = stack_trials(trials, stack), 0
    try:
        context = parallel_config(backend="dask") if backend == "dask" else nullcontext()
        with context:
            for attempt in range(1 + WORKER_DEATH_RETRIES):
                runner = Parallel(n_jobs=-1 if backend == "dask" else jobs, return_as="generator_unordered")
                try:
                    batch = list(pending)  # pending shrinks as groups finish: iterate over a copy
                    for results in runner(delayed(_run_safely)(group, config, parent) for group in batch):
                        pending.remove([spec for spec, _, _ in results])
                        for spec, status, error in results:
                            done += 1
                            report.statuses[(spec.algo, spec.seed)] = status
                            if error:
                                report.failures[(spec.algo, spec.seed)] = error
                                tqdm.write(f"FAILED {spec.algo} seed {spec.seed}:\n{error}")
                            else:  # one line per trial, so a sweep run in the background logs its progress
                                tqdm.write(f"{status} {spec.algo} seed {spec.seed} ({done}/{len(trials)})")
                        bar.set_description(f"{config.profile}: {done}/{len(trials)} trials")
                    break
                except TerminatedWorkerError as error:  # a worker was killed: the others were stopped with it
                    names = ", ".join(f"{t.algo} seed {t.seed}" for group in pending for t in group)
                    again = attempt < WORKER_DEATH_RETRIES
                    tqdm.write(
                        f"a worker process died ({str(error).splitlines()[0]}); not finished: {names}; "
                        + ("running them again (each resumes from its last checkpoint)" if again else "giving up")
                    )
            for spec in (t for group in pending for t in group):
                report.statuses[(spec.algo, spec.seed)] = "failed"
                report.failures[(spec.algo, spec.seed)] = "its worker process died on every attempt"
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        stop.set()
        poller.join()
        bar.n = sum(trial_progress(t.run_dir) for t in trials)
        bar.close()
        if client is not None:
            client.close()
    return report
