"""harness.run.sweep: a sweep killed or losing a worker keeps every trial as an uninterrupted run would leave it."""

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from harness_helpers import (
    tables_equal_but_wall_time,
)


def _sweep_process(tmp_path, algos, episodes, jobs=2):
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

    from harness.store import trial_dir

    process = _sweep_process(tmp_path, "ddpg,maddpg", 4000)
    folders = [trial_dir(tmp_path, "smoke", a, 0) for a in ("ddpg", "maddpg")]
    assert _wait_for(lambda: _training(folders), 180), "both trials must be training when the parent dies"
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert _wait_for(lambda: _free(folders), 30), "a worker outlived its sweep (it still holds its trial's lock)"


@pytest.mark.slow
def test_one_dead_worker_does_not_stop_the_sweep(tmp_path):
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

    from harness.store import trial_dir

    process = _sweep_process(tmp_path, "ddpg", 4000, jobs=1)
    assert _wait_for(lambda: _training([trial_dir(tmp_path, "smoke", "ddpg", 0)]), 180)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM and "SIGTERM: sweep stopped" in err and "KeyboardInterrupt" not in err


@pytest.mark.slow
def test_random_kills_of_workers_and_parent_leave_every_trial_as_an_uninterrupted_run(tmp_path):
    """The chaos loop: a stacked sweep (2 learners x 3 seeds, ``--stack 3``, ``--jobs 2``) killed again and again at
    random moments (SIGKILL or SIGTERM, a worker or the parent, now and then twice), each time resumed by running the
    same command, ends with every trial's rows and policy equal to an uninterrupted run's (run time aside) and no
    process left holding a trial."""
    import os
    import random
    import signal
    import subprocess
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
