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
