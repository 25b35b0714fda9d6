"""A tiny run configuration for harness tests (seconds per trial, the real code paths), and made-up trials and
results for the analysis wing."""

import contextlib
import dataclasses
import json
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from harness.analysis.results import Arm, Results
from harness.config import load_run_config

TINY = [
    "train.episodes=6",
    "train.eval_every=3",
    "train.eval_episodes=2",
    "train.checkpoint_every=2",
    "env.max_episode_steps=12",
    "learner.warmup_steps=24",
    "learner.batch_size=16",
    "learner.buffer_size=4096",
    "learner.hidden_sizes=[16, 16]",
    "learner.forward_hidden_sizes=[16]",
]


def tiny_config(*extra: str):
    return load_run_config("smoke", [*TINY, *extra])


def tables_equal_but_wall_time(a, b) -> bool:
    columns = [c for c in a.columns if c != "wall_time_s"]
    return a[columns].equals(b[columns])


def tiny_run_command(algos: str, jobs: int = 2, *overrides: str) -> list[str]:
    """``python -m harness run`` of seed 0 of ``algos`` on the tiny smoke config, ``overrides`` replacing its values,
    stored under the name ``smoke`` (a run with ``--set`` is otherwise stored as ``smoke-<config hash>``)."""
    import sys

    replaced = {o.split("=", 1)[0] for o in overrides}
    settings = [t for t in TINY if t.split("=", 1)[0] not in replaced] + list(overrides)
    command = [sys.executable, "-m", "harness", "run", "--profile", "smoke", "--name", "smoke", "--algos", algos, "--seeds", "0"]
    return command + ["--jobs", str(jobs), "--no-progress"] + [a for s in settings for a in ("--set", s)]


def fake_trial(folder, meta: dict, episodes=None, evals=None) -> None:
    """Finishes a trial made up for a test as the store checks one: its tables (``episodes`` and ``evals`` when given,
    else those already in the folder, else one zero episode and the two evaluations around it), a policy file, and a
    recorded budget that gives exactly those rows; then its manifest."""
    from harness.store import write_json, write_manifest, write_table

    defaults = {
        "episodes": pd.DataFrame({"episode": [1], "success": [False]}),
        "evals": pd.DataFrame({"episode": [0, 1], "success_rate": [0.0, 0.0]}),
    }
    for name, given in (("episodes", episodes), ("evals", evals)):
        if given is not None or not (folder / f"{name}.parquet").exists():
            write_table(folder / f"{name}.parquet", defaults[name] if given is None else given)
    rows, marks = pd.read_parquet(folder / "episodes.parquet"), pd.read_parquet(folder / "evals.parquet")["episode"]
    every = int(marks.iloc[1] - marks.iloc[0]) if len(marks) > 1 else len(rows)
    config = dict(meta.get("config", {}))
    config["train"] = {"episodes": len(rows), "eval_every": every, "eval_episodes": 1, **config.get("train", {})}
    (folder / "policy.pt").write_bytes(b"made-up weights")
    write_json(folder / "meta.json", {"status": "complete", **meta, "config": config})
    write_manifest(folder)


_OTHER = {"return": 0.0, "final_horizontal_distance_m": 0.0, "final_angle_deg": 0.0, "final_height_m": 0.0}


def made_up_results(values: dict[str, list[float]], eval_tail_repeats: bool = True, first_seed: int = 0, **env) -> Results:
    """Arms whose per-seed success and distance are ``values[arm]`` in training and at the final evaluation; with
    ``eval_tail_repeats`` False, 20 evaluations whose last 10% (two) differ from the final one."""
    config = load_run_config("paper")
    config = dataclasses.replace(config, env=dataclasses.replace(config.env, **env))
    episodes, evals = [], []
    for arm, seeds in values.items():
        for seed, v in enumerate(seeds, start=first_seed):
            episodes.append({"algo": arm, "seed": seed, "episode": 1, "success": v, "min_horizontal_distance_m": v, **_OTHER})
            marks = [(0, v), (1, v)] if eval_tail_repeats else [(e, 0.0 if e == 18 else v) for e in range(20)]
            for episode, value in marks:
                evals.append({"algo": arm, "seed": seed, "episode": episode, "success_rate": value, **_OTHER})
                evals[-1]["min_horizontal_distance_m"] = value
    arms = {arm: Arm("unit", arm) for arm in values}
    configs = {arm: config for arm in values}
    return Results("unit", arms, configs, pd.DataFrame(episodes), pd.DataFrame(evals), pd.DataFrame(), Path("."))


def assert_resumes_bit_identically(algo: str, root: Path, max_episode_steps: int = 20, overrides: tuple[str, ...] = ()) -> None:
    """Trains ``algo`` (seed 3, 8 episodes) whole, and again stopped right after its first checkpoint and resumed; the
    two trials' episodes, evaluations and diagnostics must be equal (wall time aside)."""
    import harness.run.trial as trial
    from harness.run.group import run_trial

    config = tiny_config("train.episodes=8", "train.checkpoint_every=4", f"env.max_episode_steps={max_episode_steps}", *overrides)
    assert run_trial(algo, 3, config, root / "whole") == "complete"

    class Stop(Exception):
        pass

    real = trial.save_checkpoint_file

    def save_then_stop(path, payload):
        real(path, payload)
        raise Stop

    trial.save_checkpoint_file = save_then_stop
    try:
        with pytest.raises(Stop):
            run_trial(algo, 3, config, root / "resumed")
    finally:
        trial.save_checkpoint_file = real
    assert (root / "resumed" / "checkpoint.pt").exists()
    assert run_trial(algo, 3, config, root / "resumed") == "complete"
    for name in ("episodes", "evals", "diagnostics"):
        a, b = (pd.read_parquet(root / f / f"{name}.parquet") for f in ("whole", "resumed"))
        assert tables_equal_but_wall_time(a, b), f"{algo}: {name} differ after resuming"


ROOT = Path(__file__).resolve().parents[1]


def harness_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """``python -m harness ARGS`` in a fresh process (from the repository unless ``cwd``), its output captured."""
    return subprocess.run([sys.executable, "-m", "harness", *map(str, args)], cwd=cwd or ROOT, capture_output=True, text=True)


def copied_store(store: Path, tmp_path: Path) -> tuple[Path, Path]:
    """A copy of ``store`` (the shared ``small_store``, which no test changes) and its ddpg_single seed 0 folder."""
    shutil.copytree(store, tmp_path / "copy")
    return tmp_path / "copy", tmp_path / "copy" / "smoke" / "ddpg_single" / "seed_0"


def rewrite_manifest(folder: Path, **changes) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps(manifest | changes))


@contextlib.contextmanager
def file_size_limit(limit: int):
    """This process may write no file beyond ``limit`` bytes (a full disk, as a writer sees it): an over-long write
    fails with EFBIG instead of SIGXFSZ killing the process, as it would kill a trial or ``harness report``."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)


def skip_unless_figure_bytes_checked_here() -> None:
    """Skips a test comparing figure bytes on a CPU kind not in results/reference/figures_cpus.txt (matplotlib's output
    rests on numpy floats whose last digits differ between CPU kinds)."""
    from harness.cpukind import cpu_kind

    listed = (Path(__file__).resolve().parents[1] / "results/reference/figures_cpus.txt").read_text().splitlines()
    if cpu_kind() not in [line for line in listed if line and not line.startswith("#")]:
        pytest.skip(f"figure bytes are checked only on the CPU kinds in results/reference/figures_cpus.txt, not {cpu_kind()!r}")
