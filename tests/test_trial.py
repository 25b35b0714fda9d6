"""Trials and sweeps: files and columns, determinism across --jobs, resume after a kill, Dask, failures."""

import os
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from harness_helpers import assert_resumes_bit_identically, tables_equal_but_wall_time, tiny_config, tiny_run_command

from harness.cast import ENTRANTS, PEERS
from harness.config import RunConfig
from harness.cpukind import cpu_kind, recorded_kind
from harness.run import sweep as sweep_module
from harness.run.group import run_trial
from harness.run.sweep import plan, run_sweep
from harness.store import EPISODE_COLUMNS, EVAL_COLUMNS, TIDY_COLUMNS, claim_trial, is_complete, read_json, trial_dir

ROOT = Path(__file__).resolve().parents[1]


def _tables(folder):
    return pd.read_parquet(folder / "episodes.parquet"), pd.read_parquet(folder / "evals.parquet")


def test_a_trial_writes_its_tables_meta_and_policy(tmp_path):
    config = tiny_config()
    folder = tmp_path / "t"
    assert run_trial("cd_maddpg", 0, config, folder) == "complete"
    episodes, evals = _tables(folder)
    assert list(episodes.columns) == [*TIDY_COLUMNS, *EPISODE_COLUMNS] and len(episodes) == 6
    assert list(evals.columns) == [*TIDY_COLUMNS, *EVAL_COLUMNS] and evals["episode"].tolist() == [0, 3, 6]
    assert episodes["env_steps"].is_monotonic_increasing and episodes["updates"].iloc[-1] > 0
    meta = read_json(folder / "meta.json")
    assert meta["status"] == "complete" and RunConfig.from_dict(meta["config"]) == config and meta["torch_threads"] == 1
    assert {"torch", "pybullet", "numpy"} <= set(meta["versions"]) and meta["git_commit"] and meta["cpu"]
    assert meta["cpu_kind"] == cpu_kind() and recorded_kind(meta) == cpu_kind()  # the kind the guard and CI key on
    assert 0 < meta["update_time_s"] < meta["wall_time_s"]
    assert (folder / "policy.pt").stat().st_size < 100_000 and not (folder / "checkpoint.pt").exists()
    assert run_trial("cd_maddpg", 0, config, folder) == "skipped"
    with pytest.raises(ValueError, match="another configuration"):
        run_trial("cd_maddpg", 0, tiny_config("learner.gamma=0.9"), folder)


def test_the_scripted_ceiling_and_the_random_floor_run_as_trials(tmp_path):
    run_trial("scripted_ik", 0, tiny_config("env.max_episode_steps=60"), tmp_path / "scripted")
    run_trial("random", 0, tiny_config("env.max_episode_steps=60"), tmp_path / "random")
    assert _tables(tmp_path / "scripted")[1]["success_rate"].min() == 1.0
    random_episodes, random_evals = _tables(tmp_path / "random")
    assert random_evals["success_rate"].max() < 1.0 and random_episodes["updates"].max() == 0


def test_same_seed_same_results_across_jobs_1_and_2(tmp_path):
    config = tiny_config()
    algos, seeds = ["ddpg_single", "maddpg"], [0, 1]
    one = run_sweep(config, plan(config, algos, seeds, tmp_path / "a"), jobs=1, show_progress=False)
    two = run_sweep(config, plan(config, algos, seeds, tmp_path / "b"), jobs=2, show_progress=False)
    assert one.ok and two.ok
    for algo in algos:
        for seed in seeds:
            a = _tables(trial_dir(tmp_path / "a", "smoke", algo, seed))
            b = _tables(trial_dir(tmp_path / "b", "smoke", algo, seed))
            assert tables_equal_but_wall_time(a[0], b[0]) and a[1].equals(b[1])
    seed0, seed1 = (_tables(trial_dir(tmp_path / "a", "smoke", "maddpg", s))[0] for s in seeds)
    assert not seed0["return"].equals(seed1["return"])


def test_a_killed_sweep_resumes_to_the_uninterrupted_result(tmp_path):
    args = tiny_run_command("cd_maddpg", 1, "train.episodes=60", "env.max_episode_steps=30")
    folder = trial_dir(tmp_path / "killed", "smoke", "cd_maddpg", 0)
    process = subprocess.Popen(
        [*args, "--root", str(tmp_path / "killed")], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 120
    while not (folder / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(0.3)  # let it train past the checkpoint: the kill lands mid-trial
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert (folder / "checkpoint.pt").exists() and not is_complete(folder), "the kill must land mid-trial"
    subprocess.run([*args, "--root", str(tmp_path / "killed")], cwd=ROOT, check=True, capture_output=True)
    subprocess.run([*args, "--root", str(tmp_path / "whole")], cwd=ROOT, check=True, capture_output=True)
    resumed = _tables(folder)
    whole = _tables(trial_dir(tmp_path / "whole", "smoke", "cd_maddpg", 0))
    assert tables_equal_but_wall_time(resumed[0], whole[0]) and resumed[1].equals(whole[1])
    diagnostics = [
        pd.read_parquet(f / "diagnostics.parquet") for f in (folder, trial_dir(tmp_path / "whole", "smoke", "cd_maddpg", 0))
    ]
    assert len(diagnostics[0]) and diagnostics[0].equals(diagnostics[1])


def test_a_trial_another_process_is_training_is_left_alone(tmp_path):
    folder = tmp_path / "t"
    with claim_trial(folder) as claimed:
        assert claimed
        with claim_trial(folder) as again:
            assert not again  # flock: a second open file description conflicts, even in this process
        assert run_trial("ddpg", 0, tiny_config(), folder) == "busy" and not (folder / "episodes.parquet").exists()
    assert run_trial("ddpg", 0, tiny_config(), folder) == "complete"


def test_sigterm_stops_the_sweep_and_its_workers(tmp_path):
    args = [*tiny_run_command("ddpg,maddpg", 2, "train.episodes=2000"), "--root", str(tmp_path)]
    folders = [trial_dir(tmp_path, "smoke", algo, 0) for algo in ("ddpg", "maddpg")]
    process = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not all((f / "progress.json").exists() for f in folders) and time.time() < deadline:
        time.sleep(0.05)
    assert all((f / "progress.json").exists() for f in folders), "both trials must be training when the signal lands"
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) != 0
    deadline = time.time() + 30
    while time.time() < deadline:  # a worker still training would still hold its trial's lock
        free = []
        for folder in folders:
            with claim_trial(folder) as claimed:
                free.append(claimed)
        if all(free):
            break
        time.sleep(0.2)
    assert all(free) and not any(is_complete(f) for f in folders)


def test_dask_backend_on_a_local_cluster_equals_the_local_run(tmp_path):
    from dask.distributed import LocalCluster

    config = tiny_config()
    trials_local = plan(config, ["maddpg"], [0, 1], tmp_path / "local")
    trials_dask = plan(config, ["maddpg"], [0, 1], tmp_path / "dask")
    assert run_sweep(config, trials_local, jobs=1, show_progress=False).ok
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        assert run_sweep(config, trials_dask, backend="dask", scheduler=cluster.scheduler_address, show_progress=False).ok
    for a, b in zip(trials_local, trials_dask):
        ta, tb = _tables(a.run_dir), _tables(b.run_dir)
        assert tables_equal_but_wall_time(ta[0], tb[0]) and ta[1].equals(tb[1])


def test_a_failing_trial_is_reported_and_the_sweep_goes_on(tmp_path, monkeypatch, capsys):
    real = sweep_module.run_group

    def flaky(algo, seeds, config, run_dirs, **options):
        if algo == "ddpg":
            raise RuntimeError("simulated crash")
        return real(algo, seeds, config, run_dirs, **options)

    monkeypatch.setattr(sweep_module, "run_group", flaky)
    config = tiny_config()
    report = run_sweep(config, plan(config, ["ddpg", "ddpg_single"], [0], tmp_path), jobs=1, show_progress=False)
    assert not report.ok
    assert "simulated crash" in report.failures[("ddpg", 0)] and "Traceback" in report.failures[("ddpg", 0)]
    assert report.statuses[("ddpg_single", 0)] == "complete"
    logged = capsys.readouterr().out  # one line per trial, with or without the progress bar
    assert "FAILED ddpg seed 0" in logged and "complete ddpg_single seed 0 (2/2)" in logged


def test_cli_exits_non_zero_when_a_trial_fails(tmp_path):
    args = [*tiny_run_command("ddpg_single"), "--root", str(tmp_path)]
    folder = trial_dir(tmp_path, "smoke", "ddpg_single", 0)
    folder.mkdir(parents=True)
    (folder / "checkpoint.pt").write_text("not a checkpoint")  # a corrupt checkpoint makes the trial fail
    result = subprocess.run(args, cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 1
    assert "FAILED ddpg_single seed 0" in result.stdout + result.stderr and "1 failed" in result.stdout


def test_training_diagnostics_are_recorded_per_evaluation_interval(tmp_path):
    from harness.analysis.figures import write_figures

    config = tiny_config("train.episodes=9", "train.eval_every=3")
    for algo in ("cd_maddpg", "ddpg_single", "random"):
        run_trial(algo, 0, config, trial_dir(tmp_path, "smoke", algo, 0))
    cd = pd.read_parquet(trial_dir(tmp_path, "smoke", "cd_maddpg", 0) / "diagnostics.parquet")
    episodes = pd.read_parquet(trial_dir(tmp_path, "smoke", "cd_maddpg", 0) / "episodes.parquet")
    assert set(cd["episode"]) <= {3, 6, 9} and cd["n_updates"].sum() == episodes["updates"].iloc[-1] > 0
    for column in ("critic_loss", "actor_loss", "forward_loss", "q_mean", "critic_grad_norm", "actor_grad_norm"):
        assert cd[column].notna().all()
    assert cd["critic_clipped"].between(0, 1).all() and cd["per_ess"].between(0, 1).all() and (cd["critic_grad_norm"] > 0).all()
    single = pd.read_parquet(trial_dir(tmp_path, "smoke", "ddpg_single", 0) / "diagnostics.parquet")
    assert "per_ess" not in single and "forward_loss" not in single and len(single)
    assert pd.read_parquet(trial_dir(tmp_path, "smoke", "random", 0) / "diagnostics.parquet").empty
    assert "smoke_diagnostics.png" in {p.name for p in write_figures(tmp_path, "smoke", tmp_path / "figures")}


@pytest.mark.parametrize("algo", [a for a in ENTRANTS if a not in PEERS])
def test_every_entrant_resumes_bit_identically(tmp_path, algo):
    """A trial stopped after a checkpoint and resumed equals the uninterrupted one (the random floor once did not:
    its generator was not checkpointed). The optional peers have theirs in tests/test_peers.py."""
    assert_resumes_bit_identically(algo, tmp_path)
