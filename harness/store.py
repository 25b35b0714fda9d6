"""The results store: where a trial's files live, atomic writes, and readers that concatenate trials.

Layout: ``results/runs/<profile>/<algo>/seed_<n>/`` holds ``episodes.parquet``, ``evals.parquet``,
``diagnostics.parquet`` (training diagnostics per evaluation interval; trials run before it existed lack it),
``policy.pt`` and ``meta.json`` (whose ``status: complete`` is written last). While a trial runs it also
holds ``checkpoint.pt`` (full learner state, replay included: never committed) and ``progress.json``.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pandas as pd

RESULTS_DIR = Path(__file__).resolve().parents[1] / "results"
RUNS_DIR = RESULTS_DIR / "runs"
TABLES_DIR = RESULTS_DIR / "tables"
# The columns of a trial's tables: one row per training episode, one per evaluation (means over the fixed targets).
EPISODE_COLUMNS = [
    "episode",
    "env_steps",
    "updates",
    "return",
    "success",
    "collision",
    "min_horizontal_distance_m",
    "final_horizontal_distance_m",
    "final_height_m",
    "final_angle_deg",
    "length",
    "wall_time_s",
]
DIAGNOSTIC_INDEX = ["episode", "env_steps", "updates", "n_updates"]  # then the means of what the updates report
EVAL_COLUMNS = [
    "episode",
    "env_steps",
    "success_rate",
    "collision_rate",
    "return",
    "min_horizontal_distance_m",
    "final_horizontal_distance_m",
    "final_height_m",
    "final_angle_deg",
    "length",
]


def trial_dir(root: Path, profile: str, algo: str, seed: int) -> Path:
    return Path(root) / profile / algo / f"seed_{seed}"


def _atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Runs ``write`` on a temporary file in the target folder, flushes it to disk, then renames it over ``path``
    (and flushes the folder): a reader, or a machine that lost power, sees the old file or the new one, never half."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp makes files private; results are for everyone to read
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    _atomic(path, lambda tmp: tmp.write_bytes(data))


@contextlib.contextmanager
def claim_trial(run_dir: Path) -> Iterator[bool]:
    """Holds an exclusive lock on the trial folder; yields False (and holds nothing) if another process has it.

    Two sweeps over one store (a sweep restarted while its old workers still run, or two machines on a shared
    disk) then never train the same trial at once. The lock is an ``flock`` on ``.lock``: the OS releases it
    when its process dies, so a killed trial leaves nothing to clean up.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / ".lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def write_json(path: Path, payload: dict[str, Any]) -> None:
    _atomic(path, lambda tmp: tmp.write_text(json.dumps(payload, indent=2, sort_keys=True, default=str) + "\n"))


def write_table(path: Path, frame: pd.DataFrame) -> None:
    _atomic(path, lambda tmp: frame.to_parquet(tmp, index=False))


def write_torch(path: Path, payload: Any) -> None:
    import torch

    _atomic(path, lambda tmp: torch.save(payload, tmp))


def read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        return None


def is_complete(run_dir: Path) -> bool:
    meta = read_json(Path(run_dir) / "meta.json")
    return bool(meta) and meta.get("status") == "complete"


def completed_trials(root: Path, profile: str) -> list[tuple[str, int, Path]]:
    """(algo, seed, folder) of every complete trial of a profile, sorted."""
    found = []
    for meta_path in sorted((Path(root) / profile).glob("*/seed_*/meta.json")):
        meta = read_json(meta_path)
        if meta and meta.get("status") == "complete":
            found.append((meta["algo"], int(meta["seed"]), meta_path.parent))
    return sorted(found, key=lambda t: (t[0], t[1]))


def load_tables(root: Path, profile: str, name: str, optional: bool = False) -> pd.DataFrame:
    """One tidy table (``episodes``, ``evals`` or ``diagnostics``) of every complete trial, with ``algo`` and ``seed``
    columns; with ``optional`` the trials without that file are left out (an empty table when none has it)."""
    frames = []
    for algo, seed, folder in completed_trials(root, profile):
        if optional and not (folder / f"{name}.parquet").exists():
            continue
        frame = pd.read_parquet(folder / f"{name}.parquet")
        frames.append(frame.assign(algo=algo, seed=seed))
    if not frames and optional:
        return pd.DataFrame(columns=["algo", "seed"])
    if not frames:
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}")
    return pd.concat(frames, ignore_index=True)


def profile_config(root: Path, profile: str) -> dict[str, Any]:
    """The resolved configuration (every default filled in) that the complete trials of a profile recorded: how
    analysis learns a profile's budget and thresholds from files, without building it from the profile's TOML."""
    trials = completed_trials(root, profile)
    if not trials:
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}")
    return read_json(trials[0][2] / "meta.json")["config"]


def load_meta(root: Path, profile: str) -> pd.DataFrame:
    """One row per complete trial: algo, seed and the scalar fields of its meta.json (times, steps, host)."""
    rows = []
    for _, _, folder in completed_trials(root, profile):
        meta = read_json(folder / "meta.json")
        rows.append({k: v for k, v in meta.items() if not isinstance(v, (dict, list))})
    if not rows:
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}")
    return pd.DataFrame(rows)
