"""The results store: where a trial's files live, atomic writes, and readers that concatenate trials.

Layout: ``results/runs/<profile>/<algo>/seed_<n>/`` holds ``episodes.parquet``, ``evals.parquet`` (means over the
fixed targets), ``eval_targets.parquet`` (each evaluation per target), ``diagnostics.parquet`` (training diagnostics
per evaluation interval), ``policy.pt``, ``meta.json`` and, written last, ``manifest.json`` (identity, config hash,
row counts and the SHA-256 of every file: readers verify a trial against it before using it). Every row of a
trial's tables starts with its ``profile``, ``algo`` and ``seed`` (trials run before these existed lack the
per-target and diagnostics tables and those columns: the readers add the columns). While a trial runs it also holds
``checkpoint.pt`` (full learner state, replay included: never committed), ``progress.json`` (episodes done, recent
success and distance, ETA; rewritten every few seconds) and ``episodes.live.parquet`` / ``evals.live.parquet`` (the
rows so far, rewritten at each checkpoint, to watch and plot a running trial). Only complete trials are ever
aggregated.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import re
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from envs.rollout import ROW_KEYS

RESULTS_DIR = Path(__file__).resolve().parents[1] / "results"
RUNS_DIR = RESULTS_DIR / "runs"
TABLES_DIR = RESULTS_DIR / "tables"
# The columns of a trial's tables: one row per training episode, one per evaluation (means over the fixed targets)
# and one per evaluation and target; an episode's own values (envs.rollout.ROW_KEYS) come in the same order in each.
EPISODE_VALUES = list(ROW_KEYS)
EPISODE_COLUMNS = ["episode", "env_steps", "updates", *EPISODE_VALUES, "wall_time_s"]
EVAL_TARGET_COLUMNS = ["episode", "env_steps", "target", "target_x_m", "target_y_m", *EPISODE_VALUES]
TIDY_COLUMNS = ["profile", "algo", "seed"]  # first in every row a trial writes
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


SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")
"""A profile, algorithm or seed as the store's folders name them (no separator, no leading dot: never a path)."""


def run_name(prefix: str, algo: str, trial: int) -> str:
    """``<prefix>-<algo>-<NNN>``: a selected configuration's run (``tune_test``: the held-out check; `paper_tuned`)."""
    return f"{prefix}-{algo}-{trial:03d}"


def trial_dir(root: Path, profile: str, algo: str, seed: int) -> Path:
    return Path(root) / profile / algo / f"seed_{seed}"


TRUSTED_BASES = (RESULTS_DIR.parent, Path.home(), Path(tempfile.gettempdir()), Path("/tmp"))
"""Folders whose own path is the machine's business, not the store's: links above them (a home on another disk) are
allowed; below them, every folder a write passes through must be a real folder."""


def refuse_linked_path(path: Path) -> None:
    """A :class:`StoreError` when ``path`` is a symbolic link or a file with another hard link, or when a folder on its
    way (below the deepest of :data:`TRUSTED_BASES` that holds it; every folder when none does) is a symbolic link:
    a write never lands through a planted link, in a committed folder a link points at or in a file linked
    elsewhere."""
    path = Path(os.path.abspath(path))
    try:
        mine = os.lstat(path)
    except FileNotFoundError:
        mine = None
    if mine is not None and (stat.S_ISLNK(mine.st_mode) or (stat.S_ISREG(mine.st_mode) and mine.st_nlink > 1)):
        kind = "a symbolic link" if stat.S_ISLNK(mine.st_mode) else "a file with another hard link"
        raise StoreError(f"{path} is {kind}: nothing is written through a link; delete it")
    bases = [Path(os.path.abspath(b)) for b in TRUSTED_BASES]
    base = max((b for b in bases if b in path.parents), key=lambda b: len(b.parts), default=Path(path.anchor))
    for folder in path.parents:
        if folder == base or base not in folder.parents:
            break
        if folder.is_symlink():
            raise StoreError(f"{folder} is a symbolic link: nothing is written through a link; give a real folder")


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """The one way a file is written: the path checked (:func:`refuse_linked_path`), ``write`` run on a temporary
    file in the target folder, flushed to disk, then renamed over ``path`` (and the folder flushed): a reader, or a
    machine that lost power or ran out of disk, sees the old file or the new one, never half."""
    path = Path(path)
    refuse_linked_path(path)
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
    atomic_write(path, lambda tmp: tmp.write_bytes(data))


def write_text(path: Path, text: str) -> None:
    """Writes a document or a Markdown table atomically: a full disk or a kill leaves the old file, never half."""
    atomic_write(Path(path), lambda tmp: tmp.write_text(text))


@contextlib.contextmanager
def claim_trial(run_dir: Path) -> Iterator[bool]:
    """Holds an exclusive lock on the trial folder; yields False (and holds nothing) if another process has it.

    Two sweeps over one store (a sweep restarted while its old workers still run, or two machines on a shared
    disk) then never train the same trial at once. The lock is an ``flock`` on ``.lock``: the OS releases it
    when its process dies, so a killed trial leaves nothing to clean up.
    """
    run_dir = Path(run_dir)
    refuse_links(run_dir)  # before mkdir: a dangling link is refused, not followed or tripped over
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = contextlib.ExitStack()
    try:
        lock.enter_context(exclusive(run_dir / ".lock", f"the trial {run_dir}"))
    except Busy:
        yield False
        return
    with lock:
        yield True


@contextlib.contextmanager
def exclusive(path: Path, what: str, tries: int = 10) -> Iterator[None]:
    """Holds an exclusive lock on ``path`` (an ``flock``: the OS releases it when its process dies) with this
    process's id in it, or raises :class:`Busy` naming ``what`` and the process that holds it; the file is removed
    when the lock is released, so a finished run leaves no lock file behind. The file is opened without following
    links and without truncating, and written only once it is known to be a plain file with no other hard link: a
    planted link, symbolic or hard, can neither reach nor empty a file elsewhere. Because a releasing holder removes
    the file, a lock is held only on the file the path still names (checked after locking, retried a few times)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(tries):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as error:
            raise StoreError(f"{path}: cannot be opened as a plain file ({error.strerror}): delete it") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
                raise Busy(f"{what} is in use by process {holder}: wait for it to finish or stop it") from None
            mine = os.fstat(fd)
            if not stat.S_ISREG(mine.st_mode) or mine.st_nlink > 1:
                raise StoreError(f"{path}: a lock file must be a plain file with no other hard link: delete it")
            try:
                named = os.stat(path, follow_symlinks=False)
            except FileNotFoundError:
                continue  # its last holder removed it between our open and our lock: take the new one
            if (named.st_dev, named.st_ino) != (mine.st_dev, mine.st_ino):
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
            try:
                yield
            finally:
                path.unlink(missing_ok=True)  # while still holding it: a later locker finds the path free
                fcntl.flock(fd, fcntl.LOCK_UN)
            return
        finally:
            os.close(fd)
    raise Busy(f"{what}: its lock file kept changing under {tries} attempts: try again")


STARTED = "started.json"
"""The resolved config of a trial that has started training, written before it trains and removed when it finishes:
a run under the same name with another configuration is refused while the first still trains."""


def refuse_links(run_dir: Path) -> None:
    """A :class:`StoreError` when a trial folder, or the algorithm or profile folder above it, is a symbolic link:
    a store's data never chooses where a trial is read from or trained into."""
    run_dir = Path(run_dir)
    for folder in (run_dir, run_dir.parent, run_dir.parent.parent):
        if folder.is_symlink():
            raise StoreError(f"{folder} is a symbolic link: a store holds its trials itself; copy the folder instead")


def write_json(path: Path, payload: dict[str, Any]) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(payload, indent=2, sort_keys=True, default=str) + "\n"))


def write_table(path: Path, frame: pd.DataFrame) -> None:
    atomic_write(path, lambda tmp: frame.to_parquet(tmp, index=False))


TABLE_PRECISION = "%.6g"
"""Every measured statistic a committed table publishes is written at 6 significant digits: enough for every figure
and sentence that reads it, and the same on every x86 CPU kind (numpy's SIMD paths, AVX2 or AVX-512, differ in the
16th-17th digit, so full precision would make a table regenerated on an AMD machine differ from one made on Intel)."""


def write_csv(path: Path, frame: pd.DataFrame, exact: tuple[str, ...] = ()) -> None:
    """Writes a committed table atomically: float columns at :data:`TABLE_PRECISION`, except the columns in ``exact``
    (configuration values that ran, not measurements), written in full as Python prints them."""
    shown = frame.copy()
    for column in exact:
        if pd.api.types.is_float_dtype(shown[column]):
            shown[column] = [None if pd.isna(v) else repr(float(v)) for v in shown[column]]
    atomic_write(path, lambda tmp: shown.to_csv(tmp, index=False, float_format=TABLE_PRECISION))


def publish_set(tables_dir: Path, name: str, paths: list[Path]) -> Path:
    """Writes ``<name>.tables.json`` beside a set of tables just written, last: each file's SHA-256. A set whose files
    do not all match their stamp (a writer killed half-way, a table edited by hand) is refused by :func:`check_set`."""
    stamp = Path(tables_dir) / f"{name}.tables.json"
    write_json(stamp, {"files": {Path(p).name: _sha256(Path(p)) for p in sorted(paths)}})
    return stamp


def check_set(tables_dir: Path, name: str) -> None:
    """A :class:`StoreError` unless the set ``name``'s stamp exists and every file it lists has its hash: a report is
    never built from the new tables of a killed ``aggregate`` beside the old ones."""
    stamp = Path(tables_dir) / f"{name}.tables.json"
    found = read_json(stamp)
    if not isinstance(found, dict) or not isinstance(found.get("files"), dict):
        raise StoreError(f"{stamp}: no stamp of the {name!r} tables: regenerate them (make tables PROFILE={name})")
    for file, digest in sorted(found["files"].items()):
        path = Path(tables_dir) / str(file)
        if not SAFE_NAME.fullmatch(str(file)) or not path.is_file() or _sha256(path) != digest:
            raise StoreError(
                f"{path}: not the table its set's stamp lists (a half-finished aggregate?): make tables PROFILE={name}"
            )


def tidy(rows: list[dict], columns: list[str], profile: str, algo: str, seed: int) -> pd.DataFrame:
    """A trial's rows as a table whose every row starts with the trial's profile, algo and seed."""
    frame = pd.DataFrame(rows, columns=columns)
    for position, (name, value) in enumerate(zip(TIDY_COLUMNS, (profile, algo, seed), strict=True)):
        frame.insert(position, name, pd.Series([value] * len(frame), dtype="int64" if name == "seed" else "str"))
    return frame


def write_torch(path: Path, payload: Any) -> None:
    import torch

    atomic_write(path, lambda tmp: torch.save(payload, tmp))


class StoreError(ValueError):
    """A trial folder whose files do not match their manifest, or trials that may not be averaged together."""


class Busy(StoreError):
    """Another process holds the lock (a trial it trains, a study it runs)."""


JSON_MAX_BYTES = 4 * 1024 * 1024
"""The largest JSON file the store reads (a trial's meta.json is a few kB): a planted sparse 100 GB file is refused."""


def read_bounded(path: Path, limit: int) -> bytes | None:
    """The bytes of a plain file of at most ``limit`` bytes; None when there is no such file; a :class:`StoreError`
    for a link, a FIFO or device (opened without blocking, never followed) or a file over the limit."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except FileNotFoundError:
        return None
    except OSError as error:
        raise StoreError(f"{path}: cannot be read as a plain file ({error.strerror}): delete it") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise StoreError(f"{path}: not a plain file (a FIFO, device or folder): delete it")
        if info.st_size > limit:
            raise StoreError(f"{path}: {info.st_size:,} bytes, over the {limit:,} this file may have: delete it")
        with os.fdopen(os.dup(fd), "rb") as handle:
            data = handle.read(limit + 1)
        if len(data) > limit:
            raise StoreError(f"{path}: grew over the {limit:,} bytes this file may have while being read: delete it")
        return data
    finally:
        os.close(fd)


def read_json(path: Path, limit: int = JSON_MAX_BYTES) -> dict[str, Any] | None:
    """The JSON object in ``path``; None when there is no such file; a :class:`StoreError` naming it when it is
    damaged, not a plain file, or larger than ``limit`` (:func:`read_bounded`)."""
    data = read_bounded(Path(path), limit)
    if data is None:
        return None
    try:
        return json.loads(data.decode())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise StoreError(
            f"{path} is not valid JSON ({error}): restore it (git checkout -- {path}) or delete its trial folder"
        ) from None


FINISHED = ("complete", "diverged")
"""A trial's status once it has stopped for good: trained to its budget, or stopped by its learner's divergence
(written as it stood; :func:`harness.run.trial.write_results`)."""
MANIFEST = "manifest.json"
MANIFEST_FORMAT = "cd-maddpg-trial/1"
TABLES = ("episodes", "evals", "eval_targets", "diagnostics")
TRIAL_FILES = (*(f"{table}.parquet" for table in TABLES), "policy.pt", "meta.json")
LIVE_TABLES = ("episodes", "evals")  # rewritten at each checkpoint as <table>.live.parquet while a trial runs


def config_hash(config: dict[str, Any]) -> str:
    """SHA-256 of a resolved config (every default filled in) without its profile name: a run's identity. How a
    trial was run (``--jobs``, the backend) is not part of the config, so it never changes the hash."""
    values = {key: value for key, value in config.items() if key != "profile"}
    return hashlib.sha256(json.dumps(values, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_manifest(run_dir: Path) -> dict[str, Any]:
    """Records a finished trial's identity, row counts and file hashes; written last, so its presence means complete."""
    run_dir = Path(run_dir)
    meta = read_json(run_dir / "meta.json")
    if not meta or meta.get("status") not in FINISHED:
        raise StoreError(f"{run_dir}: no finished meta.json to write a manifest for")
    files = {name: _sha256(run_dir / name) for name in TRIAL_FILES if (run_dir / name).exists()}
    rows = {
        name: int(pq.ParquetFile(run_dir / f"{name}.parquet").metadata.num_rows) for name in TABLES if f"{name}.parquet" in files
    }
    manifest = {
        "format": MANIFEST_FORMAT,
        "profile": meta["profile"],
        "algo": meta["algo"],
        "seed": int(meta["seed"]),
        "config_hash": config_hash(meta["config"]),
        "rows": rows,
        "files": files,
    }
    write_json(run_dir / MANIFEST, manifest)
    return manifest


REQUIRED_FILES = ("episodes.parquet", "evals.parquet", "meta.json")
"""What every finished trial has (a complete one its ``policy.pt`` too); the per-target and diagnostics tables came
later, so trials written before them verify without."""
_VERIFIED: dict[tuple[str, tuple], dict[str, Any]] = {}


def _fingerprint(run_dir: Path) -> tuple:
    """What a trial's verification depends on: each file's inode, size and modification time (a changed file is
    hashed again; an unchanged one is not, so one command verifies a store once)."""
    stats = []
    for name in (MANIFEST, *TRIAL_FILES):
        try:
            st = os.lstat(run_dir / name)
        except FileNotFoundError:
            continue
        stats.append((name, st.st_ino, st.st_size, st.st_mtime_ns))
    return tuple(stats)


MAX_EPISODES = 10_000_000
"""The most training episodes (and evaluation targets) a recorded config may name: 500 times the paper's 20,000,
far beyond anything trained here, so a planted ``episodes = 10**11`` is refused rather than counted."""


def expected_rows(config: dict[str, Any]) -> dict[str, int]:
    """The rows a complete trial of this resolved config has: every episode; an evaluation before training, every
    ``eval_every`` episodes and at the end; per-target rows ``eval_episodes`` per evaluation."""
    train = config["train"]
    episodes, every, per_evaluation = (train.get(k) for k in ("episodes", "eval_every", "eval_episodes"))
    if not all(
        isinstance(v, int) and not isinstance(v, bool) and 0 < v <= MAX_EPISODES for v in (episodes, every, per_evaluation)
    ):
        raise StoreError(f"a recorded train config with episodes, eval_every or eval_episodes not in 1..{MAX_EPISODES:,}")
    # 0, every multiple of eval_every up to the budget, and the budget itself (counted once): arithmetic, no set
    evals = 1 + episodes // every + (episodes % every != 0)
    return {"episodes": episodes, "evals": evals, "eval_targets": evals * per_evaluation}


def verify_trial(run_dir: Path) -> dict[str, Any]:
    """The meta.json of a finished trial after checking it against its manifest; a :class:`StoreError` naming the
    file, what differs and what to do otherwise. It checks that the folder and its files are plain (no link, no
    device: a store never reads outside itself), that the manifest names only a trial's own files and all of those
    every trial has, every file's SHA-256, the config's hash, and each table's row count against both the file and
    the recorded config. A manifest protects against accidents, careless edits and truncation; it is a checksum, not
    a signature: someone who edits a file and recomputes the manifest is not caught by it (the value checks of
    :func:`load_tables` still apply)."""
    run_dir = Path(run_dir)
    key = (str(run_dir.absolute()), _fingerprint(run_dir))
    if key in _VERIFIED:
        return dict(_VERIFIED[key])
    remedy = f"restore the folder (git checkout -- {run_dir}) or delete it to retrain the trial"
    refuse_links(run_dir)
    manifest = read_json(run_dir / MANIFEST)
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        raise StoreError(f"{run_dir / MANIFEST} is missing or not a manifest of this harness: {remedy}")
    files, rows = manifest.get("files"), manifest.get("rows")
    if not isinstance(files, dict) or not isinstance(rows, dict) or not set(files) <= set(TRIAL_FILES):
        raise StoreError(f"{run_dir / MANIFEST} names files that are not a trial's own ({', '.join(TRIAL_FILES)}): {remedy}")
    for name, digest in files.items():
        path = run_dir / name
        if path.is_symlink() or not path.is_file():
            raise StoreError(f"{path} is missing, a link or not a plain file: {remedy}")
        if _sha256(path) != digest:
            raise StoreError(f"{path} differs from its manifest (SHA-256): {remedy}")
    meta = read_json(run_dir / "meta.json")
    finished = meta.get("status") if isinstance(meta, dict) else None
    required = REQUIRED_FILES + (("policy.pt",) if finished == "complete" else ())
    missing = [name for name in required if name not in files]
    if finished not in FINISHED or missing:
        raise StoreError(
            f"{run_dir}: not a finished trial (status {finished!r}; missing {', '.join(missing) or 'nothing'}): {remedy}"
        )
    if not isinstance(meta.get("config"), dict) or config_hash(meta["config"]) != manifest.get("config_hash"):
        raise StoreError(f"{run_dir}: its config's hash differs from its manifest's: {remedy}")
    _check_rows(run_dir, meta, rows, remedy)
    verified = meta | {"manifest": manifest}
    _VERIFIED[key] = verified
    return verified


def _check_rows(run_dir: Path, meta: dict[str, Any], rows: dict[str, Any], remedy: str) -> None:
    """Each table's row count: the file's own, the manifest's, and the recorded config's (a diverged trial: at most)."""
    try:
        expected = expected_rows(meta["config"])
    except (KeyError, TypeError, ValueError):
        raise StoreError(f"{run_dir / 'meta.json'}: its config has no readable train budget: {remedy}") from None
    for name in TABLES:
        path = run_dir / f"{name}.parquet"
        if name not in rows:
            if path.exists() and name in ("episodes", "evals"):
                raise StoreError(f"{run_dir / MANIFEST}: no row count for {path.name}: {remedy}")
            continue
        actual = int(pq.ParquetFile(path).metadata.num_rows)
        if rows[name] != actual:
            raise StoreError(f"{path}: {actual} rows, its manifest says {rows[name]}: {remedy}")
        if name == "diagnostics":
            bound, exact = max(0, expected["evals"] - 1), False  # one row per interval in which updates ran
        else:
            bound, exact = expected[name], meta["status"] == "complete"
        if (exact and actual != bound) or actual > bound:
            want = f"{bound}" if exact else f"at most {bound}"
            raise StoreError(f"{path}: {actual} rows where its recorded config gives {want}: {remedy}")


CANONICAL_SEED = re.compile(r"0|[1-9][0-9]{0,18}")
"""A seed as a folder names it: a non-negative integer without leading zeros (and below 2^63)."""


def check_place(run_dir: Path, manifest: dict[str, Any]) -> dict[str, str]:
    """A trial in the store sits at ``<profile>/<algo>/seed_<n>``, and its manifest must say the same, in names a
    profile or algorithm may have (so a path built from them stays where it is built). Returns the place."""
    run_dir = Path(run_dir).absolute()
    place = {"profile": run_dir.parent.parent.name, "algo": run_dir.parent.name, "seed": run_dir.name.removeprefix("seed_")}
    recorded = {key: str(manifest.get(key)) for key in place}
    if place != recorded or not all(SAFE_NAME.fullmatch(value) for value in place.values()):
        raise StoreError(
            f"{run_dir}: its manifest names {recorded}, its place in the store {place}: move the folder back or delete it"
        )
    if not CANONICAL_SEED.fullmatch(place["seed"]) or isinstance(manifest.get("seed"), bool):
        # seed_00 beside seed_0 would be a second trial of seed 0, counted twice in every mean
        raise StoreError(
            f"{run_dir}: a seed folder is named seed_<n> with n in canonical form (seed_{place['seed'].lstrip('0') or '0'})"
        )
    return place


def is_complete(run_dir: Path) -> bool:
    """Whether a trial finished: its manifest, written last, exists (:func:`verify_trial` checks what it says)."""
    return (Path(run_dir) / MANIFEST).exists()


def _flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def differing_keys(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The ``section.key`` names whose values differ between two resolved configs (the profile name aside), each
    compared as stored (JSON): a tuple in one and the same list read from a meta.json in the other do not differ."""
    flat_a, flat_b = (_flatten(json.loads(json.dumps(c, default=str))) for c in (a, b))
    return sorted(k for k in set(flat_a) | set(flat_b) if k != "profile" and flat_a.get(k) != flat_b.get(k))


def check_same_config(root: Path, profile: str, config: dict[str, Any]) -> None:
    """Refuses, before anything trains, a run whose resolved config differs from the complete trials already stored
    under its profile name (they could never be averaged together)."""
    for _, _, folder in completed_trials(root, profile):
        stored = read_json(folder / "meta.json")["config"]
        if config_hash(stored) != config_hash(config):
            raise StoreError(
                f"{Path(root) / profile} holds complete trials of another configuration (they differ in "
                f"{', '.join(differing_keys(stored, config))}): give this run another --name or --root"
            )
        break  # completed_trials has checked that they all share one configuration
    run_started = Path(root) / profile / STARTED
    if run_started.exists():
        started = read_json(run_started)
        folders = [d for d in (Path(root) / profile).glob("*/seed_*") if d.is_dir()]
        finished = bool(folders) and all(is_complete(d) for d in folders)  # then its complete trials speak for it
        if isinstance(started, dict) and config_hash(started) != config_hash(config) and not finished:
            raise StoreError(
                f"{Path(root) / profile} is being trained with another configuration (they differ in "
                f"{', '.join(differing_keys(started, config))}): give this run another --name or --root (or delete "
                f"{run_started} if that run is gone)"
            )
    for path in sorted((Path(root) / profile).glob(f"*/seed_*/{STARTED}")):
        started = read_json(path)
        if isinstance(started, dict) and config_hash(started) != config_hash(config) and not is_complete(path.parent):
            raise StoreError(
                f"{path.parent} is a trial of another configuration that has started training (they differ in "
                f"{', '.join(differing_keys(started, config))}): give this run another --name or --root"
            )


def claim_run_name(root: Path, profile: str, config: dict[str, Any]) -> None:
    """Checks a run against what its name holds (:func:`check_same_config`) and records its configuration as the
    name's (``<root>/<profile>/started.json``), both under one lock per run name: of two runs started at once under
    one name with different configurations, the second is refused before either trains."""
    with exclusive(Path(root) / profile / ".lock", f"the run name {profile} under {root}"):
        check_same_config(root, profile, config)
        write_json(Path(root) / profile / STARTED, config)


def migrate(root: Path) -> list[Path]:
    """Writes the manifest of every complete trial under ``root`` that has none (trials from before manifests), after
    checking that its meta.json names the profile, algorithm and seed of its folder; returns the folders."""
    written = []
    for meta_path in sorted(Path(root).glob("*/*/seed_*/meta.json")):
        folder = meta_path.parent
        meta = read_json(meta_path)
        if (folder / MANIFEST).exists() or not meta or meta.get("status") != "complete":
            continue
        check_place(folder, meta)  # meta.json names the profile, algo and seed as a manifest does
        write_manifest(folder)
        try:  # a manifest blesses only rows that match the recorded budget
            verify_trial(folder)
        except StoreError:
            (folder / MANIFEST).unlink()
            raise
        written.append(folder)
    return written


def completed_trials(root: Path, profile: str) -> list[tuple[str, int, Path]]:
    """(algo, seed, folder) of every complete trial of a profile, sorted, each verified against its manifest. Refuses,
    naming the trials and the keys, trials of one profile whose configs differ (they may not be averaged)."""
    found, configs = [], {}
    for manifest_path in sorted((Path(root) / profile).glob(f"*/seed_*/{MANIFEST}")):
        meta = verify_trial(manifest_path.parent)
        check_place(manifest_path.parent, meta["manifest"])
        found.append((meta["algo"], int(meta["seed"]), manifest_path.parent))
        configs.setdefault(config_hash(meta["config"]), (manifest_path.parent, meta["config"]))
    if len(configs) > 1:
        (first, a), (second, b) = list(configs.values())[:2]
        keys = differing_keys(a, b)
        raise StoreError(
            f"profile {profile!r} under {root} holds trials of {len(configs)} configurations, which are never averaged: "
            f"{first} and {second} differ in {', '.join(keys)}; keep one configuration per profile (a run with "
            "--set is stored under a name of its own)"
        )
    return sorted(found, key=lambda t: (t[0], t[1]))


def stale_trials(trials: list[tuple[str, int, Path]], config: dict[str, Any]) -> list[str]:
    """The complete trials (of :func:`completed_trials`) whose recorded config is not ``config``, as 'algo seed N'."""
    expected = config_hash(config)
    return [f"{algo} seed {seed}" for algo, seed, folder in trials if read_json(folder / MANIFEST)["config_hash"] != expected]


RATES = ("success", "collision", "success_rate", "collision_rate")
NON_NEGATIVE = ("min_horizontal_distance_m", "final_horizontal_distance_m", "final_angle_deg", "length", "env_steps")
KEYS = {"episodes": ["episode"], "evals": ["episode"], "eval_targets": ["episode", "target"], "diagnostics": ["episode"]}


def check_values(frame: pd.DataFrame, path: Path) -> None:
    """A :class:`StoreError` naming the file and the field where a trial's table holds what no trial writes: a
    column of text where a trial writes numbers (every column but the profile, algo and seed keys), a missing or
    non-finite number, a rate outside [0, 1], a negative distance, angle, length or step count, a row
    twice, or training episodes that are not 1, 2, ... in order. Every reader of the store reads through this."""
    name = Path(path).name.removesuffix(".parquet")
    keys = [k for k in KEYS.get(name, []) if k in frame]
    if keys and frame.duplicated(keys).any():
        raise StoreError(f"{path}: rows repeated for the same {' and '.join(keys)}")
    if name == "episodes" and not frame["episode"].reset_index(drop=True).equals(pd.Series(range(1, len(frame) + 1))):
        raise StoreError(f"{path}: episodes are not numbered 1 to {len(frame)} in order")
    for column in frame.columns:
        values = frame[column]
        if column in TIDY_COLUMNS or values.empty:  # an empty table's columns hold nothing, of whatever type
            continue
        if not (pd.api.types.is_numeric_dtype(values) or pd.api.types.is_bool_dtype(values)):
            raise StoreError(f"{path}: {column} is not a numeric column (a trial writes numbers only beside its keys)")
        numbers = values.astype("float64")
        if not np.isfinite(numbers.to_numpy()).all():
            raise StoreError(f"{path}: {column} holds a missing or non-finite value")
        if column in RATES and not numbers.between(0.0, 1.0).all():
            raise StoreError(f"{path}: {column} holds a rate outside [0, 1]")
        if column in NON_NEGATIVE and (numbers < 0).any():
            raise StoreError(f"{path}: {column} holds a negative value")


def load_tables(root: Path, profile: str, name: str, optional: bool = False) -> pd.DataFrame:
    """One table (``episodes``, ``evals``, ``eval_targets`` or ``diagnostics``) of every complete trial of a profile,
    with ``algo`` and ``seed`` as its last columns (as for trials written before rows carried them), each trial
    verified (:func:`verify_trial`) and its values checked (:func:`check_values`); with ``optional`` the trials
    without that file are left out (an empty table when none has it)."""
    frames, columns = [], {}
    for algo, seed, folder in completed_trials(root, profile):
        if optional and not (folder / f"{name}.parquet").exists():
            continue
        frame = pd.read_parquet(folder / f"{name}.parquet").drop(columns=TIDY_COLUMNS, errors="ignore")
        check_values(frame, folder / f"{name}.parquet")
        columns.setdefault(algo, set(frame.columns))
        if set(frame.columns) != columns[algo]:  # a seed whose table lost (or gained) a column
            differ = sorted(columns[algo] ^ set(frame.columns))
            raise StoreError(f"{folder / f'{name}.parquet'}: its columns differ from the other {algo} trials' in {differ}")
        frames.append(frame.assign(algo=algo, seed=seed))
    if not frames and optional:
        return pd.DataFrame(columns=["algo", "seed"])
    if not frames:
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}")
    return pd.concat(frames, ignore_index=True)


def read_progress(run_dir: Path) -> dict[str, Any] | None:
    """A running trial's ``progress.json`` (episodes, of, and, from this harness on, recent success and distance, the
    last evaluation's success and the ETA); None when there is none or it cannot be read (the trial reports that)."""
    try:
        progress = read_json(Path(run_dir) / "progress.json")
    except StoreError:
        return None
    return progress if isinstance(progress, dict) and isinstance(progress.get("episodes"), int) else None


def profile_config(root: Path, profile: str) -> dict[str, Any]:
    """The resolved configuration (every default filled in) that the complete trials of a profile recorded: how
    analysis learns a profile's budget and thresholds from files, without building it from the profile's TOML."""
    trials = completed_trials(root, profile)
    if not trials:
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}")
    return read_json(trials[0][2] / "meta.json")["config"]


def load_meta(root: Path, profile: str) -> pd.DataFrame:
    """One row per complete trial: algo, seed and the scalar fields of its meta.json (times, steps, host), lists as
    tuples (a stacked trial's group, ``stack_seeds``); the nested config and versions are left out."""
    rows = []
    for _, _, folder in completed_trials(root, profile):
        meta = read_json(folder / "meta.json")
        rows.append({k: tuple(v) if isinstance(v, list) else v for k, v in meta.items() if not isinstance(v, dict)})
    if not rows:
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}")
    return pd.DataFrame(rows)
