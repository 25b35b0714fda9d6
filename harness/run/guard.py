"""The reproduction guard: retrain the first episodes of committed trials and compare them with what was committed.

Bit-equality holds only on the CPU kind a trial ran on: torch's float32 kernels (MKL, ATen's AVX2 or AVX-512
paths) and numpy's SIMD ufuncs round differently on an AVX2 AMD EPYC, an AVX-512 AMD EPYC and an AVX-512 Intel
Xeon, and a last-bit difference in the first gradient step grows into different episodes. So the guard compares with
the committed trial itself where this machine's CPU kind (:mod:`harness.cpukind`: model name and vector level) is
the one the trial's ``meta.json`` records, and otherwise with the prefix that today's code retrained on this kind
(``results/reference/reproduction_guard.parquet``, written by ``python -m harness guard --write``), which still
catches any later change of the numbers.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import pandas as pd

from ..config import RunConfig
from ..cpukind import cpu_kind, recorded_kind
from ..store import RESULTS_DIR, RUNS_DIR, read_json, write_table
from .group import run_group

GUARD_EPISODES = 50
# One trial per learner family (the single agent, independent per-joint learners, centralized critics, curiosity
# replay) and the random floor: (profile, algo, seed).
GUARDED = (
    ("paper", "ddpg_single", 0),
    ("paper", "ddpg", 0),
    ("paper", "maddpg", 0),
    ("paper", "cd_maddpg", 0),
    ("paper", "random", 0),
    # The tuned configurations at the paper's budget exercise knobs the default ones never use (no gradient clipping,
    # the pre-tanh penalty, the small output init, the raw forward model).
    ("paper_tuned-ddpg-014", "ddpg", 0),
    ("paper_tuned-ddpg_single-013", "ddpg_single", 0),
    ("paper_tuned-maddpg-009", "maddpg", 0),
    ("paper_tuned-cd_maddpg-015", "cd_maddpg", 0),
)
REFERENCE_PATH = RESULTS_DIR / "reference" / "reproduction_guard.parquet"
KEYS = ["cpu", "profile", "algo", "seed"]


def retrain_prefix(folder: Path, episodes: int = GUARD_EPISODES, group_with: tuple[int, ...] = ()) -> pd.DataFrame:
    """The first ``episodes`` episode rows of the committed trial in ``folder``, retrained now from its recorded config
    (the same trial cut short: nothing the first episodes depend on changes with the budget); with ``group_with``,
    trained in a group beside those other seeds (a seed's rows must not depend on its group-mates)."""
    meta = read_json(folder / "meta.json")
    config = RunConfig.from_dict(meta["config"])
    config = dataclasses.replace(config, train=dataclasses.replace(config.train, episodes=episodes, checkpoint_every=episodes))
    seed = int(meta["seed"])
    with tempfile.TemporaryDirectory() as scratch:
        seeds = [seed, *group_with]
        run_group(meta["algo"], seeds, config, [Path(scratch) / f"seed_{s}" for s in seeds])
        return pd.read_parquet(Path(scratch) / f"seed_{seed}" / "episodes.parquet")


def expected_prefix(
    profile: str, algo: str, seed: int, runs: Path = RUNS_DIR, reference: Path = REFERENCE_PATH
) -> tuple[pd.DataFrame, str] | None:
    """What the retrained prefix must equal on this CPU, and where that comes from; None when nothing here says."""
    folder = runs / profile / algo / f"seed_{seed}"
    cpu = cpu_kind()
    if recorded_kind(read_json(folder / "meta.json")) == cpu:
        return pd.read_parquet(folder / "episodes.parquet").head(GUARD_EPISODES), f"the committed trial {folder}"
    if reference.exists():
        table = pd.read_parquet(reference)
        rows = table[(table.cpu == cpu) & (table.profile == profile) & (table.algo == algo) & (table.seed == seed)]
        if len(rows):
            return rows.drop(columns=KEYS).reset_index(drop=True), f"{reference} (CPU {cpu})"
    return None


def write_reference(runs: Path = RUNS_DIR, reference: Path = REFERENCE_PATH) -> Path:
    """Retrains every guarded prefix on this machine and records it under this CPU kind, replacing that kind's rows."""
    cpu = cpu_kind()
    frames = [retrain_prefix(runs / p / a / f"seed_{s}").assign(cpu=cpu, profile=p, algo=a, seed=s) for p, a, s in GUARDED]
    table = pd.concat(frames, ignore_index=True)
    if reference.exists():
        table = pd.concat([pd.read_parquet(reference).query("cpu != @cpu"), table], ignore_index=True)
    columns = KEYS + [c for c in table.columns if c not in KEYS and c != "wall_time_s"]
    write_table(reference, table[columns].sort_values([*KEYS, "episode"]).reset_index(drop=True))
    return reference


def check_guarded(runs: Path = RUNS_DIR, reference: Path = REFERENCE_PATH) -> list[tuple[str, bool]]:
    """Each guarded trial's verdict: one line saying what its retrained prefix was compared with, and whether it is
    equal (every column but the wall time); a trial with no reference for this CPU kind counts as not equal."""
    verdicts = []
    for profile, algo, seed in GUARDED:
        name = f"{profile} {algo} seed {seed}"
        expected = expected_prefix(profile, algo, seed, runs, reference)
        if expected is None:
            verdicts.append((f"{name}: no reference for this CPU (run with --write)", False))
            continue
        rows, source = expected
        retrained = retrain_prefix(runs / profile / algo / f"seed_{seed}")
        columns = [c for c in rows.columns if c != "wall_time_s"]
        same = retrained[columns].equals(rows[columns])
        verdicts.append((f"{name}: {'equal to' if same else 'DIFFERS from'} {source}", same))
    return verdicts
