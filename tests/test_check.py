"""harness.analysis.check: the CI gate fails on what it cannot read as a success rate, and a baseline comes from
its profile's own configuration only."""

import shutil

from harness_helpers import (
    ROOT,
    harness_cli,
    tiny_config,
)


def test_the_ci_gate_fails_on_a_non_finite_success():
    from harness.analysis.check import compare

    assert compare({"maddpg": float("nan")}, {"maddpg": {"success": 0.5, "tolerance": 0.25}})


def test_a_baseline_is_written_only_from_the_profiles_own_configuration(tmp_path):
    from harness.run.sweep import plan, run_sweep

    baseline = tmp_path / "smoke.json"
    shutil.copy(ROOT / "results" / "baselines" / "smoke.json", baseline)
    config = tiny_config("train.episodes=2")
    assert run_sweep(config, plan(config, ["ddpg"], [0], tmp_path / "runs"), jobs=1, show_progress=False).ok
    result = harness_cli("check", "--profile", "smoke", "--root", tmp_path / "runs", "--write-baseline", "--baseline", baseline)
    assert result.returncode == 2 and "not of the profile's own configuration" in result.stderr
    assert baseline.read_text() == (ROOT / "results" / "baselines" / "smoke.json").read_text()


def test_the_gate_compares_the_configuration_and_the_seeds_it_gates(small_store, tmp_path):
    """Round-3 attacks 4, 16 and 17: trials of another configuration stored as ``smoke`` passed; a baseline of
    ``{}``, one whose learners are empty or whose success is a string passed or failed with a traceback. Now each is
    one line and exit status 2, and a store with fewer seeds than the baseline's fails."""
    import json

    from harness.run.sweep import plan, run_sweep

    other = tiny_config("train.episodes=2")
    runs = tmp_path / "runs"
    assert run_sweep(other, plan(other, ["ddpg"], [0], runs), jobs=1, show_progress=False).ok
    result = harness_cli("check", "--profile", "smoke", "--root", runs)
    assert result.returncode == 2 and "ran another configuration" in result.stderr
    committed = json.loads((ROOT / "results" / "baselines" / "smoke.json").read_text())
    for broken, why in (
        ({}, "no CPU kinds"),
        ({**committed, "cpus": {"x": {"algorithms": {}}}}, "has no learners"),
        ({**committed, "cpus": {"x": {"algorithms": {"ddpg": {"success": "7.5", "tolerance": 0.1, "seeds": 3}}}}}, "finite"),
        ({k: v for k, v in committed.items() if k != "config_hash"}, "no configuration hash"),
    ):
        path = tmp_path / "baseline.json"
        path.write_text(json.dumps(broken))
        result = harness_cli("check", "--profile", "smoke", "--root", small_store, "--baseline", path)
        assert result.returncode == 2 and why in result.stderr and "Traceback" not in result.stderr
    from harness.analysis.check import compare

    entry = {"success": 0.5, "tolerance": 0.25, "seeds": 3}
    assert compare({"ddpg": 0.9}, {"ddpg": entry}, {"ddpg": 2}) == ["DDPG: 2 seed(s) in the store, the baseline's 3"]
    assert compare({"ddpg": 0.9}, {"ddpg": entry}, {"ddpg": 3}) == []
