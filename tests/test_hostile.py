"""The store under attack or accident: checkpoints that cannot run code or resume damaged, references that resume
exactly. Each test reproduces a failure seen before the fix."""

import os
import pickle

import pandas as pd
import pytest
from harness_helpers import assert_resumes_bit_identically, tables_equal_but_wall_time, tiny_config
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.cast import ENTRANTS, PEERS
from harness.run.checkpoint import CheckpointError, load_checkpoint_file, save_checkpoint_file
from harness.run.group import run_trial


class _Payload:
    """Unpickling this runs a shell command (the attack of a crafted checkpoint)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path):
    import torch

    marker = tmp_path / "pwned"
    for path, write in (
        (tmp_path / "raw.pt", lambda p: p.write_bytes(pickle.dumps(_Payload(marker)))),
        (tmp_path / "torch.pt", lambda p: torch.save({"agent": _Payload(marker)}, p)),
    ):
        write(path)
        with pytest.raises(CheckpointError, match="delete .* to restart this trial from scratch"):
            load_checkpoint_file(path)
    # a checkpoint with a valid header and hash whose payload still smuggles code: the unpickler refuses it
    import hashlib
    import io
    import json

    buffer = io.BytesIO()
    torch.save({"agent": _Payload(marker)}, buffer)
    data = buffer.getvalue()
    header = json.dumps({"format": "cd-maddpg-checkpoint/1", "size": len(data), "sha256": hashlib.sha256(data).hexdigest()})
    (tmp_path / "signed.pt").write_bytes(header.encode() + b"\n" + data)
    with pytest.raises(CheckpointError, match="more than tensors and plain data"):
        load_checkpoint_file(tmp_path / "signed.pt")
    assert not marker.exists()


@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ckpt")
    config = tiny_config("train.episodes=4", "train.checkpoint_every=2")
    import harness.run.trial as trial

    captured = {}
    real = trial.save_checkpoint_file

    def keep(path, payload):
        real(path, payload)
        captured.setdefault("bytes", path.read_bytes())

    trial.save_checkpoint_file = keep
    try:
        run_trial("cd_maddpg", 0, config, folder / "t")
    finally:
        trial.save_checkpoint_file = real
    return captured["bytes"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_garbled_checkpoint_is_refused_with_its_path(tmp_path, checkpoint_bytes, data):
    garbled = bytearray(checkpoint_bytes)
    start = data.draw(st.integers(0, len(garbled) - 1))
    for offset in range(start, min(start + 64, len(garbled))):
        garbled[offset] = data.draw(st.integers(0, 255))
    cut = data.draw(st.sampled_from([None, len(garbled) // 2, 10]))
    if bytes(garbled) == checkpoint_bytes and cut is None:
        return  # the draw changed nothing
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(bytes(garbled[:cut] if cut else garbled))
    with pytest.raises(CheckpointError, match=str(path)):
        load_checkpoint_file(path)


def test_checkpoints_round_trip_numpy_arrays_numbers_and_tensors(tmp_path):
    import numpy as np
    import torch

    payload = {"a": np.arange(5, dtype=np.int64), "b": [np.float64(1.5), (True, None)], "t": torch.ones(2), "big": 2**100}
    save_checkpoint_file(tmp_path / "c.pt", payload)
    back = load_checkpoint_file(tmp_path / "c.pt")
    assert isinstance(back["a"], np.ndarray) and back["a"].tolist() == [0, 1, 2, 3, 4] and back["b"] == [1.5, (True, None)]
    assert torch.equal(back["t"], torch.ones(2)) and back["big"] == 2**100


@pytest.mark.parametrize("algo", [a for a in ENTRANTS if a not in PEERS])
def test_every_entrant_resumes_bit_identically(tmp_path, algo):
    """A trial stopped after a checkpoint and resumed equals the uninterrupted one (the random floor once did not:
    its generator was not checkpointed). The optional peers have theirs in tests/test_peers.py."""
    assert_resumes_bit_identically(algo, tmp_path)


def _copy(store, tmp_path):
    import shutil

    shutil.copytree(store, tmp_path / "copy")
    return tmp_path / "copy", tmp_path / "copy" / "smoke" / "ddpg_single" / "seed_0"


@pytest.mark.parametrize(
    "tamper",
    [
        "halve_episodes",
        "force_success",
        "drop_column",
        "relabel_algo",
        "relabel_seed",
        "truncate_meta",
        "delete_policy",
    ],
)
def test_a_tampered_trial_never_reaches_a_table(small_store, tmp_path, tamper):
    import json

    from harness.analysis.tables import write_tables
    from harness.store import StoreError

    root, folder = _copy(small_store, tmp_path)
    episodes = pd.read_parquet(folder / "episodes.parquet")
    meta = json.loads((folder / "meta.json").read_text())
    if tamper == "halve_episodes":
        episodes.head(len(episodes) // 2).to_parquet(folder / "episodes.parquet")
    elif tamper == "force_success":
        episodes.assign(success=True).to_parquet(folder / "episodes.parquet")
    elif tamper == "drop_column":
        episodes.drop(columns="success").to_parquet(folder / "episodes.parquet")
    elif tamper in ("relabel_algo", "relabel_seed"):
        meta["algo" if tamper == "relabel_algo" else "seed"] = "maddpg" if tamper == "relabel_algo" else 7
        (folder / "meta.json").write_text(json.dumps(meta))
    elif tamper == "truncate_meta":
        (folder / "meta.json").write_text((folder / "meta.json").read_text()[:40])
    else:
        (folder / "policy.pt").unlink()
    with pytest.raises(StoreError, match=str(folder)):
        write_tables(root, "smoke", tmp_path / "tables")


def test_trials_of_two_configs_are_never_averaged(small_store, tmp_path):
    from harness.analysis.tables import write_tables
    from harness.run.group import run_trial as run
    from harness.store import StoreError, trial_dir

    root, _ = _copy(small_store, tmp_path)
    other = tiny_config("train.episodes=4", "learner.batch_size=8")
    assert run("ddpg_single", 2, other, trial_dir(root, "smoke", "ddpg_single", 2)) == "complete"
    with pytest.raises(StoreError, match=r"2 configurations.*differ in learner\.batch_size"):
        write_tables(root, "smoke", tmp_path / "tables")
    assert write_tables(small_store, "smoke", tmp_path / "clean")  # the untouched store still aggregates


def _cli(*args, cwd=None):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    return subprocess.run([sys.executable, "-m", "harness", *map(str, args)], cwd=cwd or root, capture_output=True, text=True)


def test_nothing_is_written_outside_root_or_out(small_store, tmp_path):
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    watched = [*sorted((repo / "results/tables").iterdir()), *sorted((repo / "figures").iterdir()), repo / "README.md"]
    before = {p: p.stat().st_mtime_ns for p in watched}
    root, _ = _copy(small_store, tmp_path)
    for command in ("aggregate", "figures"):
        result = _cli(command, "--profile", "smoke", "--root", root)
        assert result.returncode == 0, result.stderr
    assert (root / "tables" / "smoke_final.csv").exists() and (root / "figures" / "smoke_fig5_success_rate.png").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    refused = _cli("report", "--profile", "smoke", "--tables", empty)
    assert refused.returncode == 2 and "--out" in refused.stderr and "Traceback" not in refused.stderr
    missing = _cli("report", "--profile", "smoke", "--tables", empty, "--out", tmp_path / "docs")
    assert missing.returncode == 2 and "no tables of profile 'smoke'" in missing.stderr
    assert {p: p.stat().st_mtime_ns for p in watched} == before


def test_a_profile_name_cannot_reach_outside_and_a_bad_toml_is_named(tmp_path):
    escape = _cli("aggregate", "--profile", "../../elsewhere/x")
    assert escape.returncode == 2 and "a name is up to 100 letters, digits" in escape.stderr
    broken = tmp_path / "mine.toml"
    broken.write_text("[train\nepisodes = 3\n")
    bad = _cli("run", "--profile", broken, "--dry-run")
    assert bad.returncode == 2 and str(broken) in bad.stderr and "not valid TOML" in bad.stderr
    broken.write_text('extends = "smoke"\n[train]\nepisodes = 3\ncheckpoint_every = 1\n')
    plan = _cli("run", "--profile", broken, "--dry-run", "--root", tmp_path / "runs")
    assert plan.returncode == 0 and str(tmp_path / "runs" / "mine" / "ddpg" / "seed_0") in plan.stdout


def test_a_damaged_store_is_one_line_not_a_traceback(small_store, tmp_path):
    root, folder = _copy(small_store, tmp_path)
    (folder / "meta.json").write_text("{")
    result = _cli("aggregate", "--profile", "smoke", "--root", root)
    assert result.returncode == 2 and "Traceback" not in result.stderr and str(folder / "meta.json") in result.stderr


def test_bad_env_input_is_refused_by_name(env):
    import numpy as np

    env.reset(seed=0)
    for action in (np.ones(6, bool), np.ones(6, np.complex64), np.array(["a"] * 6), np.ones(6, np.float16)):
        with pytest.raises(ValueError, match="action must be real numbers"):
            env.step(action)
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['targte_xy'\]"):
        env.reset(options={"targte_xy": (0.3, 0.3)})
    from envs import EnvConfig

    with pytest.raises(TypeError, match="EnvConfig.home_q_deg=.*expected numbers"):
        EnvConfig(home_q_deg=("0",) * 6)


def test_copies_and_pickles_are_fresh_envs_and_a_closed_env_says_so():
    import copy

    import numpy as np

    from envs import UR5SuctionEnv

    original = UR5SuctionEnv()
    original.reset(seed=0, options={"target_xy": (0.4, 0.3)})
    tip = original.robot.tip_pose()[0].copy()
    for twin in (copy.deepcopy(original), pickle.loads(pickle.dumps(original))):
        assert twin.sim.client != original.sim.client and twin.config == original.config
        twin.reset(seed=1)
        twin.step(np.ones(6, np.float32))
        twin.close()
    assert np.array_equal(original.robot.tip_pose()[0], tip)  # stepping a copy never moves the original
    original.close()
    with pytest.raises(RuntimeError, match="closed"):
        original.step(np.zeros(6, np.float32))


def test_an_env_dropped_without_close_releases_its_client():
    import gc

    import pybullet as p

    from envs import UR5SuctionEnv

    env = UR5SuctionEnv()
    client = env.sim.client
    del env
    gc.collect()
    assert not p.isConnected(client)


def test_run_settings_that_cannot_work_are_refused_when_built():
    from harness.config import load_run_config

    for override, message in (
        ("train.eval_seed=-1", "eval_seed=-1: must be >= 0"),
        ("learner.device='cuda'", "no usable CUDA device"),
    ):
        with pytest.raises(ValueError, match=message):
            load_run_config("smoke", [override])


def _sweep_process(tmp_path, algos, episodes, jobs=2):
    import subprocess
    from pathlib import Path

    from harness_helpers import tiny_run_command

    args = [*tiny_run_command(algos, jobs, f"train.episodes={episodes}"), "--root", str(tmp_path)]
    root = Path(__file__).resolve().parents[1]
    return subprocess.Popen(args, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(condition, seconds):
    import time

    deadline = time.time() + seconds
    while time.time() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return False


def _children(pid):
    from pathlib import Path

    found = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":\t", 1) for line in status.read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        if fields.get("PPid", "").strip() == str(pid):
            found.append(int(status.parent.name))
    return found


def _training(folders):
    return all((f / "progress.json").exists() for f in folders)


def _free(folders):
    from harness.store import claim_trial

    states = []
    for folder in folders:
        with claim_trial(folder) as claimed:
            states.append(claimed)
    return all(states)


@pytest.mark.slow
def test_killing_the_sweep_alone_leaves_no_orphan_workers(tmp_path):
    import signal

    from harness.store import trial_dir

    process = _sweep_process(tmp_path, "ddpg,maddpg", 4000)
    folders = [trial_dir(tmp_path, "smoke", a, 0) for a in ("ddpg", "maddpg")]
    assert _wait_for(lambda: _training(folders), 180), "both trials must be training when the parent dies"
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert _wait_for(lambda: _free(folders), 30), "a worker outlived its sweep (it still holds its trial's lock)"


@pytest.mark.slow
def test_one_dead_worker_does_not_stop_the_sweep(tmp_path):
    import os
    import signal
    from pathlib import Path

    from harness.store import is_complete, trial_dir

    process = _sweep_process(tmp_path, "ddpg,ddpg_single,maddpg", 400)
    folders = [trial_dir(tmp_path, "smoke", a, 0) for a in ("ddpg", "ddpg_single")]
    assert _wait_for(lambda: _training(folders), 180)
    trainers = [pid for pid in _children(process.pid) if b"popen_loky" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert trainers, "no worker process found"
    os.kill(trainers[0], signal.SIGKILL)
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err[-2000:]
    assert "a worker process died" in out + err and "running them again" in out + err
    assert all(is_complete(trial_dir(tmp_path, "smoke", a, 0)) for a in ("ddpg", "ddpg_single", "maddpg"))
    assert "complete: " in out


@pytest.mark.slow
def test_sigterm_is_reported_as_sigterm_with_its_exit_status(tmp_path):
    import signal

    from harness.store import trial_dir

    process = _sweep_process(tmp_path, "ddpg", 4000, jobs=1)
    assert _wait_for(lambda: _training([trial_dir(tmp_path, "smoke", "ddpg", 0)]), 180)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM and "SIGTERM: sweep stopped" in err and "KeyboardInterrupt" not in err


def test_verify_checks_the_committed_trials_against_the_profile_as_it_is_now():
    ok = _cli("verify", "--profile", "smoke")
    assert ok.returncode == 0 and "15 complete trial(s) of 'smoke' verified" in ok.stdout
    changed = _cli("verify", "--profile", "smoke", "--set", "learner.gamma=0.9", "--name", "smoke")
    assert changed.returncode == 1 and "ran with another config than the profile's now" in changed.stderr


@pytest.mark.slow
def test_random_kills_of_workers_and_parent_leave_every_trial_as_an_uninterrupted_run(tmp_path):
    """The chaos loop: a stacked sweep (2 learners x 3 seeds, ``--stack 3``, ``--jobs 2``) killed again and again at
    random moments (SIGKILL or SIGTERM, a worker or the parent, now and then twice), each time resumed by running the
    same command, ends with every trial's rows and policy equal to an uninterrupted run's (run time aside) and no
    process left holding a trial."""
    import contextlib
    import os
    import random
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import torch
    from harness_helpers import TINY

    from harness.store import is_complete, trial_dir

    repo = Path(__file__).resolve().parents[1]
    settings = [s for s in TINY if not s.startswith(("train.episodes", "train.checkpoint_every"))]
    settings += ["train.episodes=24", "train.checkpoint_every=3"]

    def command(root):
        args = ["run", "--profile", "smoke", "--name", "smoke", "--algos", "ddpg,maddpg", "--seeds", "0-2"]
        args += ["--stack", "3", "--jobs", "2", "--no-progress", "--root", str(root)]
        return [sys.executable, "-m", "harness", *args, *[a for s in settings for a in ("--set", s)]]

    whole, chaos = tmp_path / "whole", tmp_path / "chaos"
    assert subprocess.run(command(whole), cwd=repo, capture_output=True).returncode == 0
    rng, kills = random.Random(20261218), 0
    trials = [trial_dir(chaos, "smoke", a, s) for a in ("ddpg", "maddpg") for s in range(3)]
    while not all(is_complete(t) for t in trials) and kills < 40:
        process = subprocess.Popen(command(chaos), cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(1.0, 6.0))
        if process.poll() is None:
            workers = [p for p in _children(process.pid) if b"popen_loky" in Path(f"/proc/{p}/cmdline").read_bytes()]
            targets = [process.pid, *workers]
            for _ in range(2 if rng.random() < 0.25 else 1):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(rng.choice(targets), rng.choice([signal.SIGKILL, signal.SIGTERM]))
                kills += 1
        try:
            process.wait(timeout=120)
        except subprocess.TimeoutExpired:  # a worker was killed and the parent goes on: let it finish or kill it
            process.kill()
            process.wait()
        assert _wait_for(lambda: _free(trials), 60), "a process outlived its sweep (it still holds a trial's lock)"
    assert subprocess.run(command(chaos), cwd=repo, capture_output=True).returncode == 0
    assert kills >= 5, "the sweep finished before it was killed often enough to test anything"
    for a, b in zip([trial_dir(whole, "smoke", al, s) for al in ("ddpg", "maddpg") for s in range(3)], trials):
        for name in ("episodes", "evals", "eval_targets", "diagnostics"):
            assert tables_equal_but_wall_time(pd.read_parquet(a / f"{name}.parquet"), pd.read_parquet(b / f"{name}.parquet"))
        pa, pb = torch.load(a / "policy.pt", weights_only=True), torch.load(b / "policy.pt", weights_only=True)
        assert all(torch.equal(pa[k][n], pb[k][n]) for k in pa for n in pa[k])
