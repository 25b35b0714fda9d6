"""A set of results opened once: a profile's complete trials, or arms drawn from several stored runs (one learner of
each, as ``paper_tuned`` joins four runs and ``paper``'s random floor), each trial verified against its manifest and
its values checked once (:func:`harness.store.load_tables`). It hands out each arm's typed configuration, the episode
and evaluation tables, the per-seed finals and :meth:`Results.scores`, the per-seed arrays every statistic reads.

An arm is what a comparison names: in a profile, a learner (``cd_maddpg``); in a joined set, any name for one learner
of one run (``today`` and ``selected`` DDPG-Single are two arms). Tables keep the arm in their ``algo`` column.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from envs.config import EnvConfig

from ..cast import show_as
from ..config import RunConfig
from ..finals import FINAL_SOURCES, per_seed_final, seed_values, smoothing_window
from ..store import StoreError, completed_trials, load_meta, load_tables, read_json
from .stats import smooth

DESCENT_FRACTION = 0.1
"""The "initial descent" of a distance curve: its drop over the first 10% of training."""
CONVERGENCE_FRACTION = 0.1
""""Converges": the last 10% of training against the 10% before it."""
DERIVED_SOURCES = ("initial_descent", "late_trend", "eval_last_4")
"""Per-seed quantities beside the finals' sources (:func:`Results.scores`): of the training curves, and the mean of
the last :data:`LAST_EVALUATIONS` evaluations (a final that one noisy snapshot cannot swing)."""
LAST_EVALUATIONS = 4


@dataclass(frozen=True)
class Arm:
    """One learner of one stored run: ``run`` is the folder under the store's root a profile or named run keeps its
    trials in, ``algo`` the learner's id there."""

    run: str
    algo: str
    root: Path | None = None
    """The store the run is in, where it is not the one of the results it belongs to (:meth:`Results.beside`)."""


@dataclass(frozen=True, eq=False)
class Results:
    """Arms' tables, opened and checked once; build with :meth:`open` (a profile) or :meth:`join` (arms of runs)."""

    name: str
    arms: Mapping[str, Arm]
    configs: Mapping[str, RunConfig]
    episodes: pd.DataFrame
    evals: pd.DataFrame
    meta: pd.DataFrame
    root: Path
    _scores: dict[tuple[str, str, str], np.ndarray] = dataclasses.field(default_factory=dict, init=False, repr=False)
    """Each (arm, source, metric) computed once: a report asks for the same arrays many times."""

    def __post_init__(self) -> None:
        """The labels the arms' outside learners gave themselves are shown from now on (:func:`harness.cast.show_as`),
        checked: a label is display text, and one that is not is refused with the run it came from."""
        if "label" not in self.meta:
            return
        for algo, text in self.meta[["algo", "label"]].dropna().drop_duplicates().itertuples(index=False):
            try:
                show_as(str(algo), text)
            except ValueError as error:
                raise StoreError(f"{self.root / self.arms[algo].run / str(algo)}: meta.json: {error}") from None

    @classmethod
    def open(cls, root: Path, profile: str) -> Results:
        """Every complete trial of one profile (or named run); each learner is an arm of its own name."""
        episodes, evals = load_tables(root, profile, "episodes"), load_tables(root, profile, "evals")
        arms = {algo: Arm(profile, algo) for algo in sorted(set(episodes["algo"]))}
        return cls(profile, arms, _configs(root, arms), episodes, evals, load_meta(root, profile), Path(root))

    @classmethod
    def join(cls, root: Path, name: str, arms: Mapping[str, Arm]) -> Results:
        """The named arms, each one learner of one run (a run's files are read once however many arms it gives)."""
        runs = sorted({arm.run for arm in arms.values()})
        tables = {
            run: (load_tables(root, run, "episodes"), load_tables(root, run, "evals"), load_meta(root, run)) for run in runs
        }
        parts: list[list[pd.DataFrame]] = [[], [], []]
        for arm_name, arm in arms.items():
            for part, frame in zip(parts, tables[arm.run]):
                picked = frame[frame["algo"] == arm.algo]
                if picked.empty:
                    raise FileNotFoundError(
                        f"no complete trial of {arm.algo!r} in run {arm.run!r} under {root} (arm {arm_name!r})"
                    )
                part.append(picked.assign(algo=arm_name))
        episodes, evals, meta = (pd.concat(part, ignore_index=True) for part in parts)
        return cls(name, dict(arms), _configs(root, arms), episodes, evals, meta, Path(root))

    def beside(self, other: Results) -> Results:
        """These arms and another store's, as one set: a learner of one's own beside the committed built-ins of the
        same profile, without copying either store. A ValueError when an arm is in both (which one would a table
        show?) or the two ran different configurations (they may not share a table)."""
        both = sorted(set(self.arms) & set(other.arms))
        if both:
            raise ValueError(f"{', '.join(both)} in both {self.root} and {other.root}: train it into one store only")
        if other.config() != self.config():
            raise ValueError(f"the {other.name!r} trials in {other.root} ran another configuration than those in {self.root}")
        arms = dict(self.arms) | {name: dataclasses.replace(arm, root=other.root) for name, arm in other.arms.items()}
        episodes, evals, meta = (
            pd.concat([getattr(self, part), getattr(other, part)], ignore_index=True) for part in ("episodes", "evals", "meta")
        )
        return Results(self.name, arms, dict(self.configs) | dict(other.configs), episodes, evals, meta, self.root)

    def of_seeds(self, seeds: Iterable[int]) -> Results:
        """The same arms on these seeds only (a confirmation read on new seeds alone)."""
        keep = set(seeds)

        def pick(frame: pd.DataFrame) -> pd.DataFrame:
            return frame[frame["seed"].isin(keep)].reset_index(drop=True) if "seed" in frame else frame

        return dataclasses.replace(self, episodes=pick(self.episodes), evals=pick(self.evals), meta=pick(self.meta))

    def seeds(self, arm: str) -> list[int]:
        """The seeds of one arm, in order."""
        return sorted(int(s) for s in set(self.evals.loc[self.evals["algo"] == arm, "seed"]))

    def config(self, arm: str | None = None) -> RunConfig:
        """An arm's resolved configuration; without ``arm``, the one every arm shares (a ValueError when they differ)."""
        if arm is not None:
            return self.configs[arm]
        first, *others = self.configs.values()
        if any(other != first for other in others):
            raise ValueError(f"the arms of {self.name!r} ran with different configurations: name the arm")
        return first

    @property
    def env(self) -> EnvConfig:
        """The task every arm ran (a ValueError when the arms' tasks differ)."""
        first, *others = (config.env for config in self.configs.values())
        if any(other != first for other in others):
            raise ValueError(f"the arms of {self.name!r} ran different tasks")
        return first

    @property
    def budget(self) -> int:
        """Training episodes of the longest trial."""
        return int(self.episodes["episode"].max())

    @functools.cached_property
    def finals(self) -> pd.DataFrame:
        """Per arm, seed, source and metric: the final value (:func:`harness.finals.per_seed_final`)."""
        return per_seed_final(self.episodes, self.evals)

    def table(self, name: str) -> pd.DataFrame:
        """An optional per-trial table (``eval_targets``, ``diagnostics``) of the arms' trials that have it."""
        frames = []
        for root, run in sorted({(arm.root or self.root, arm.run) for arm in self.arms.values()}):
            frame = load_tables(root, run, name, optional=True)
            for arm_name, arm in self.arms.items():
                if (arm.root or self.root, arm.run) == (root, run):
                    frames.append(frame[frame["algo"] == arm.algo].assign(algo=arm_name))
        return pd.concat(frames, ignore_index=True)

    def scores(self, arm: str, source: str, metric: str) -> np.ndarray:
        """The per-seed values ``[n_seeds]`` (seed order) of one arm's ``metric``: a final (``source`` one of
        :data:`harness.finals.FINAL_SOURCES`) or a quantity of its training curves (:data:`DERIVED_SOURCES`)."""
        key = (arm, source, metric)
        if key not in self._scores:
            if source == "initial_descent":
                values = initial_descent(self.episodes, arm)
            elif source == "late_trend":
                values = late_trend(self.episodes, arm, metric)
            elif source == "eval_last_4":
                values = last_evaluations(self.evals, arm, metric, LAST_EVALUATIONS)
            elif source in FINAL_SOURCES:
                values = seed_values(self.finals, arm, source, metric)
            else:
                raise ValueError(f"unknown source {source!r}: one of {', '.join((*FINAL_SOURCES, *DERIVED_SOURCES))}")
            values.flags.writeable = False  # shared by every caller
            self._scores[key] = values
        return self._scores[key]


def completed_seeds(root: Path, arm: Arm) -> set[int]:
    """The seeds of one arm's complete trials (each verified by the store), without reading their tables."""
    return {seed for algo, seed, _ in completed_trials(root, arm.run) if algo == arm.algo}


def _configs(root: Path, arms: Mapping[str, Arm]) -> dict[str, RunConfig]:
    """Each arm's configuration, typed, from the meta.json its trials recorded (verified by the store)."""
    return {name: stored_config(root, arm.run, arm.algo) for name, arm in arms.items()}


def stored_config(root: Path, run: str, algo: str | None = None) -> RunConfig:
    """The resolved configuration a run's complete trials (of ``algo``, or its first) recorded, typed: what a
    section that needs no table reads; a :class:`StoreError` naming the file when this harness cannot read it."""
    trials = [folder for name, _, folder in completed_trials(root, run) if algo in (None, name)]
    if not trials:
        raise FileNotFoundError(f"no complete trials of {algo or 'any learner'} in run {run!r} under {root}")
    try:
        stored = read_json(trials[0] / "meta.json")["config"]
        return RunConfig.from_dict({"profile": run, **stored})  # the folder names the profile
    except (KeyError, TypeError, ValueError) as error:
        raise StoreError(f"{trials[0] / 'meta.json'}: its config is not one this harness can read: {error}") from error


def curves(episodes: pd.DataFrame, arm: str, column: str) -> tuple[np.ndarray, np.ndarray]:
    """Episode numbers and the per-seed smoothed curves ``[seeds, episodes]`` of one arm (episodes all seeds have)."""
    pivot = episodes[episodes.algo == arm].pivot_table(index="seed", columns="episode", values=column).dropna(axis=1)
    return pivot.columns.to_numpy(), smooth(pivot.to_numpy(np.float64), smoothing_window(pivot.shape[1]))


def initial_descent(episodes: pd.DataFrame, arm: str) -> np.ndarray:
    """Per seed: how far the smoothed minimum-distance curve falls (m) from its first full window to
    ``DESCENT_FRACTION`` of training."""
    x, smoothed = curves(episodes, arm, "min_horizontal_distance_m")
    k = max(1, int(DESCENT_FRACTION * len(x))) - 1
    return smoothed[:, min(smoothing_window(len(x)), k + 1) - 1] - smoothed[:, k]


def last_evaluations(evals: pd.DataFrame, arm: str, metric: str, k: int) -> np.ndarray:
    """Per seed (in seed order): the mean of ``metric`` over its last ``k`` evaluations (``success`` reads the
    evaluations' success rate)."""
    column = "success_rate" if metric == "success" else metric
    rows = evals[evals.algo == arm].sort_values(["seed", "episode"])
    return rows.groupby("seed", sort=True)[column].apply(lambda s: s.iloc[-k:].mean()).to_numpy(np.float64)


def late_trend(episodes: pd.DataFrame, arm: str, column: str) -> np.ndarray:
    """Per seed: mean of ``column`` over the last ``CONVERGENCE_FRACTION`` of training minus its mean over the window before."""
    values = episodes[episodes.algo == arm].pivot_table(index="seed", columns="episode", values=column).dropna(axis=1)
    values = values.to_numpy(np.float64)
    k = max(1, int(CONVERGENCE_FRACTION * values.shape[1]))
    return values[:, -k:].mean(axis=1) - values[:, -2 * k : -k].mean(axis=1)
