"""harness.__main__ and harness.cli: every command writes only where told, says a bad input or an empty store in one
line, and works on a store of one's own."""

import shutil
from pathlib import Path

import pytest
from harness_helpers import (
    ROOT,
    copied_store,
    harness_cli,
)

from harness.store import StoreError


def test_nothing_is_written_outside_root_or_out(small_store, tmp_path):

    repo = Path(__file__).resolve().parents[1]
    watched = [*sorted((repo / "results/tables").iterdir()), *sorted((repo / "figures").iterdir()), repo / "README.md"]
    watched.append(repo / "paper_repro.md")
    before = {p: p.stat().st_mtime_ns for p in watched}
    root, _ = copied_store(small_store, tmp_path)
    for command in ("aggregate", "figures"):
        result = harness_cli(command, "--profile", "smoke", "--root", root)
        assert result.returncode == 0, result.stderr
    assert (root / "tables" / "smoke_final.csv").exists() and (root / "figures" / "smoke_fig5_success_rate.png").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    refused = harness_cli("report", "--profile", "smoke", "--tables", empty)
    assert refused.returncode == 2 and "--out" in refused.stderr and "Traceback" not in refused.stderr
    missing = harness_cli("report", "--profile", "smoke", "--tables", empty, "--out", tmp_path / "docs")
    assert missing.returncode == 2 and "no tables of profile 'smoke'" in missing.stderr
    own = harness_cli("report", "--profile", "smoke", "--root", root)  # round-3 attack 3: it rewrote paper_repro.md
    assert own.returncode == 0, own.stderr
    assert (root / "paper_repro.md").exists() and (root / "README.md").exists()  # written under the root it was given
    assert {p: p.stat().st_mtime_ns for p in watched} == before


def test_a_damaged_store_is_one_line_not_a_traceback(small_store, tmp_path):
    root, folder = copied_store(small_store, tmp_path)
    (folder / "meta.json").write_text("{")
    result = harness_cli("aggregate", "--profile", "smoke", "--root", root)
    assert result.returncode == 2 and "Traceback" not in result.stderr and str(folder / "meta.json") in result.stderr


def test_verify_checks_the_committed_trials_against_the_profile_as_it_is_now():
    ok = harness_cli("verify", "--profile", "smoke")
    assert ok.returncode == 0 and "15 complete trial(s) of 'smoke' verified" in ok.stdout
    changed = harness_cli("verify", "--profile", "smoke", "--set", "learner.gamma=0.9", "--name", "smoke")
    assert changed.returncode == 1 and "ran with another config than the profile's now" in changed.stderr


def test_tuning_with_a_root_of_ones_own_writes_only_under_it(tmp_path):
    from harness.study import TUNING_ROOT

    watched = [
        *(ROOT / "results" / "tables").glob("tuning_*"),
        *(ROOT / "figures").glob("tuning_search*"),
        ROOT / "paper_repro.md",
    ]
    before = {p: p.stat().st_mtime_ns for p in watched}
    shutil.copytree(TUNING_ROOT, tmp_path / "tuning")
    result = harness_cli("tuning", "--root", tmp_path / "tuning")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "tuning" / "tables" / "tuning_trials.csv").exists()
    assert (tmp_path / "tuning" / "figures" / "tuning_search.png").exists()
    assert {p: p.stat().st_mtime_ns for p in watched} == before


def test_verify_and_watch_say_so_in_one_line_when_there_is_nothing(tmp_path):
    for command in ("verify", "watch"):
        result = harness_cli(command, "--profile", "nothing_here", "--root", tmp_path)
        assert result.returncode == 2 and result.stderr.splitlines()[-1].startswith("error: no profile and no trials")
    empty = harness_cli("verify", "--profile", "smoke", "--root", tmp_path)
    assert empty.returncode == 2 and "nothing to verify" in empty.stderr


def test_watch_shows_a_garbled_progress_file_as_blanks_and_skips_a_folder_it_did_not_make(tmp_path):
    from harness.analysis.live import running_trials

    (tmp_path / "smoke" / "ddpg" / "seed_x").mkdir(parents=True)
    (tmp_path / "smoke" / "ddpg" / "seed_x" / "progress.json").write_text('{"episodes": 3}')
    garbled = tmp_path / "smoke" / "ddpg" / "seed_1"
    garbled.mkdir()
    (garbled / "progress.json").write_text('{"episodes": 3, "of": "many", "recent_min_distance_m": [1], "eta_s": true}')
    table = running_trials(tmp_path, "smoke")
    assert list(table.seed) == [1] and table.recent_min_distance_cm.isna().all() and table.eta_min.isna().all()


def test_a_name_too_long_for_a_folder_is_one_line():
    result = harness_cli("run", "--profile", "smoke", "--name", "x" * 300, "--dry-run")
    assert result.returncode == 2 and "up to 100 letters" in result.stderr and "Traceback" not in result.stderr


def test_a_store_of_ones_own_reaches_tables_documents_figures_and_scenes(tmp_path):
    """``make reproduce ROOT=dir`` step by step on a one-trial `quick` store with short episodes: every step exits 0,
    report finds the trials where a ROOT store keeps them and skips the sections the store has no table for, and
    nothing committed changes."""
    from harness_helpers import TINY

    root = tmp_path / "mine"
    watched = [*sorted((ROOT / "results" / "tables").iterdir()), *sorted((ROOT / "figures").glob("*.png")), ROOT / "README.md"]
    before = {p: p.stat().st_mtime_ns for p in watched}
    settings = [a for s in TINY for a in ("--set", s)]
    steps = [
        ["run", "--profile", "quick", "--name", "quick", "--algos", "ddpg_single", "--seeds", "0", "--jobs", "1", *settings],
        ["aggregate", "--profile", "quick"],
        ["tolerance", "--profile", "quick"],
        ["report", "--profile", "quick", "--tables", root / "tables", "--out", root],
        ["figures", "--profile", "quick"],
    ]
    for step in steps:
        result = harness_cli(*step, "--root", root, *(["--no-progress"] if step[0] == "run" else []))
        assert result.returncode == 0, (step[0], result.stderr[-2000:])
        if step[0] == "report":
            assert "skipped section quick_ablations" in result.stdout and "updated" in result.stdout
    scenes = harness_cli("scenes", "--out", root / "figures")
    assert scenes.returncode == 0, scenes.stderr[-2000:]
    assert (root / "README.md").exists() and (root / "figures" / "quick_fig5_success_rate.png").exists()
    assert (root / "tables" / "quick_claims.csv").exists() and (root / "figures" / "fig3_scene_front.png").exists()
    assert {p: p.stat().st_mtime_ns for p in watched} == before


def test_a_dangling_trial_link_and_an_out_that_is_a_file_are_one_line(small_store, tmp_path):
    from harness.store import claim_trial

    folder = tmp_path / "smoke" / "ddpg" / "seed_0"
    folder.parent.mkdir(parents=True)
    folder.symlink_to(tmp_path / "gone")
    with pytest.raises(StoreError, match="is a symbolic link"):
        with claim_trial(folder):
            pass
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    result = harness_cli("aggregate", "--profile", "smoke", "--root", small_store, "--out", blocker)
    assert result.returncode == 2 and result.stderr.startswith("error:") and "Traceback" not in result.stderr


@pytest.mark.parametrize(
    ("toml", "args", "says"),
    [
        ("extends = 5\n", ["run", "--dry-run"], "it names another profile, as a string"),
        ('extends = "smoke"\ntrain = 5\n', ["run", "--dry-run"], "[train] is a table of keys, not a value"),
        (None, ["watch", "--profile", "smoke", "--every", "nan"], "seconds between 0 and 86,400"),
        (None, ["watch", "--profile", "smoke", "--every", "inf"], "seconds between 0 and 86,400"),
        (None, ["run", "--profile", "smoke", "--seeds", "0-3000000000", "--dry-run"], "a seed range holds 1 to 10,000"),
        (None, ["run", "--profile", "smoke", "--seeds", str(2**63), "--dry-run"], "seeds must be at most 2,147,483,647"),
    ],
)
def test_bad_values_of_round_3_are_one_line_errors(tmp_path, toml, args, says):
    """Round-3 attack 16: each of these was a traceback (or, for a seed range of 3e9, a list being built)."""
    if toml is not None:
        (tmp_path / "bad.toml").write_text(toml)
        args = [args[0], "--profile", tmp_path / "bad.toml", *args[1:], "--root", tmp_path / "runs"]
    result = harness_cli(*args)
    assert result.returncode == 2 and says in result.stderr and "Traceback" not in result.stderr
