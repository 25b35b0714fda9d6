"""Every promise kept with a stranger's store (issue 28's table of attacks, one test each): nothing in a store chooses
what runs or where anything is written, every check checks what it claims, commands write only where told. Each
test failed on the code before the fix."""

import contextlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from harness_helpers import tiny_config

from harness.store import StoreError, load_tables, verify_trial

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def copy(small_store, tmp_path):
    shutil.copytree(small_store, tmp_path / "copy")
    return tmp_path / "copy", tmp_path / "copy" / "smoke" / "ddpg_single" / "seed_0"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "harness", *map(str, args)], cwd=ROOT, capture_output=True, text=True)


def _rewrite_manifest(folder, **changes):
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps(manifest | changes))


def test_a_planted_lock_link_reaches_nothing(copy, tmp_path):
    from harness.run.group import run_group

    root, folder = copy
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    (folder / ".lock").unlink(missing_ok=True)
    (folder / ".lock").symlink_to(victim)
    with pytest.raises(StoreError, match="cannot be opened as a plain file"):
        run_group("ddpg_single", [0], tiny_config("train.episodes=4"), [folder])
    assert victim.read_text() == "keep me"


def test_an_entry_point_in_a_stored_meta_is_never_imported_unnamed(copy, tmp_path):
    from harness.run.agents import stored_agent

    meta = {"algo": "evil", "entry_point": "evil_module:factory"}
    with pytest.raises(StoreError, match="runs only when you name it"):
        stored_agent(meta)
    with pytest.raises(StoreError, match="runs only when you name it"):
        stored_agent({"algo": "os:system"})
    assert stored_agent(meta, trusted=("evil_module:factory",)) == "evil_module:factory"
    assert stored_agent({"algo": "sb3_td3", "entry_point": "peers.sb3:sb3_td3"}) == "peers.sb3:sb3_td3"
    assert stored_agent({"algo": "maddpg"}) == "maddpg"


@pytest.mark.parametrize(
    "tamper",
    ["empty_files", "listed_outside", "listed_device", "rows_wrong", "file_deleted", "truncated_rows", "folder_link"],
)
def test_a_manifest_checks_every_file_a_trial_has_and_its_rows(copy, tmp_path, tamper):
    root, folder = copy
    manifest = json.loads((folder / "manifest.json").read_text())
    if tamper == "empty_files":
        _rewrite_manifest(folder, files={})
    elif tamper == "listed_outside":
        _rewrite_manifest(folder, files={**manifest["files"], "../../../../etc/hostname": "0" * 64})
    elif tamper == "listed_device":
        _rewrite_manifest(folder, files={**manifest["files"], "/dev/zero": "0" * 64})
    elif tamper == "rows_wrong":
        _rewrite_manifest(folder, rows={**manifest["rows"], "episodes": manifest["rows"]["episodes"] + 1})
    elif tamper == "file_deleted":
        (folder / "evals.parquet").unlink()
    elif tamper == "truncated_rows":  # two of the episodes kept, the manifest recomputed to match them
        from harness.store import write_manifest, write_table

        write_table(folder / "episodes.parquet", pd.read_parquet(folder / "episodes.parquet").head(2))
        write_manifest(folder)
    else:
        moved = tmp_path / "elsewhere"
        shutil.move(folder, moved)
        folder.symlink_to(moved)
    with pytest.raises(StoreError):
        verify_trial(folder)
    with pytest.raises(StoreError):
        load_tables(root, "smoke", "episodes")


def test_migrate_never_blesses_rows_that_do_not_match_the_budget(copy):
    from harness.store import migrate, write_table

    root, folder = copy
    write_table(folder / "episodes.parquet", pd.read_parquet(folder / "episodes.parquet").head(2))
    (folder / "manifest.json").unlink()
    with pytest.raises(StoreError, match="rows where its recorded config gives"):
        migrate(root)
    assert not (folder / "manifest.json").exists()


@pytest.mark.parametrize(
    ("table", "column", "value", "says"),
    [
        ("evals", "success_rate", float("nan"), "missing or non-finite"),
        ("evals", "success_rate", 9.0, "rate outside"),
        ("episodes", "min_horizontal_distance_m", -0.1, "negative"),
        ("episodes", "duplicate", None, "repeated|rows where its recorded config gives"),
        ("evals", "empty", None, "rows"),
        ("episodes", "drop", "success", "columns differ from the other ddpg_single trials' in \\['success'\\]"),
    ],
)
def test_a_value_no_trial_writes_is_refused_even_with_a_recomputed_manifest(copy, table, column, value, says):
    from harness.store import write_manifest, write_table

    root, folder = copy
    frame = pd.read_parquet(folder / f"{table}.parquet")
    if column == "duplicate":
        frame = pd.concat([frame, frame.tail(1)], ignore_index=True)
    elif column == "empty":
        frame = frame.head(0)
    elif column == "drop":
        frame = frame.drop(columns=value)
    else:
        frame.loc[frame.index[-1], column] = value
    write_table(folder / f"{table}.parquet", frame)
    write_manifest(folder)  # the careful forger: the manifest matches the edited file
    with pytest.raises(StoreError, match=says):
        load_tables(root, "smoke", table)


def test_the_ci_gate_fails_on_a_non_finite_success():
    from harness.analysis.check import compare

    assert compare({"maddpg": float("nan")}, {"maddpg": {"success": 0.5, "tolerance": 0.25}})


def test_an_edited_journal_score_selects_nothing(tmp_path):
    from harness.study import TUNING_ROOT, trials_table

    shutil.copytree(TUNING_ROOT, tmp_path / "tuning")
    journal = tmp_path / "tuning" / "ddpg_single" / "journal.log"
    lines = journal.read_text().splitlines()
    for i, line in enumerate(lines):
        entry = json.loads(line)
        if entry["op_code"] == 6 and entry.get("values"):  # a trial's final value
            entry["values"] = [entry["values"][0] + 1.0]
            lines[i] = json.dumps(entry)
            break
    journal.write_text("\n".join(lines) + "\n")
    with pytest.raises(StoreError, match="scores differ from those of its evaluations CSV"):
        trials_table(tmp_path / "tuning")


def test_tuning_with_a_root_of_ones_own_writes_only_under_it(tmp_path):
    from harness.study import TUNING_ROOT

    watched = [
        *(ROOT / "results" / "tables").glob("tuning_*"),
        *(ROOT / "figures").glob("tuning_search*"),
        ROOT / "paper_repro.md",
    ]
    before = {p: p.stat().st_mtime_ns for p in watched}
    shutil.copytree(TUNING_ROOT, tmp_path / "tuning")
    result = _cli("tuning", "--root", tmp_path / "tuning")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "tuning" / "tables" / "tuning_trials.csv").exists()
    assert (tmp_path / "tuning" / "figures" / "tuning_search.png").exists()
    assert {p: p.stat().st_mtime_ns for p in watched} == before


def test_a_baseline_is_written_only_from_the_profiles_own_configuration(tmp_path):
    from harness.run.sweep import plan, run_sweep

    baseline = tmp_path / "smoke.json"
    shutil.copy(ROOT / "results" / "baselines" / "smoke.json", baseline)
    config = tiny_config("train.episodes=2")
    assert run_sweep(config, plan(config, ["ddpg"], [0], tmp_path / "runs"), jobs=1, show_progress=False).ok
    result = _cli("check", "--profile", "smoke", "--root", tmp_path / "runs", "--write-baseline", "--baseline", baseline)
    assert result.returncode == 2 and "not of the profile's own configuration" in result.stderr
    assert baseline.read_text() == (ROOT / "results" / "baselines" / "smoke.json").read_text()


def test_documents_are_written_atomically(tmp_path, monkeypatch):
    from harness.store import write_text

    doc = tmp_path / "README.md"
    doc.write_text("the old text")

    def fail(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", fail)
    with pytest.raises(OSError, match="disk full"):
        write_text(doc, "new text")
    monkeypatch.undo()
    assert doc.read_text() == "the old text" and [p.name for p in tmp_path.iterdir()] == ["README.md"]


@contextlib.contextmanager
def _file_size_limit(limit: int):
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


def test_a_document_written_under_a_real_file_size_limit_keeps_its_old_text(tmp_path):
    from harness.store import write_csv, write_text

    doc, table, naive = tmp_path / "README.md", tmp_path / "final.csv", tmp_path / "naive.md"
    for path in (doc, table, naive):
        path.write_text("the old text, kept")
    with _file_size_limit(16 * 1024):
        with pytest.raises(OSError):
            naive.write_text("x" * 40_000)  # the limit bites: a plain write leaves 16 KB of a 40 KB text
        with pytest.raises(OSError):
            write_text(doc, "x" * 40_000)
        with pytest.raises(OSError):
            write_csv(table, pd.DataFrame({"value": range(10_000)}))
    assert naive.stat().st_size == 16 * 1024
    assert doc.read_text() == table.read_text() == "the old text, kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "final.csv", "naive.md"]  # no temporary left


def test_provenance_under_a_real_file_size_limit_leaves_no_git_index_lock(tmp_path, monkeypatch):
    from harness.run import provenance

    repo = tmp_path / "repo"
    (repo / "harness").mkdir(parents=True)
    (repo / "harness" / "code.py").write_text("x = 1\n")
    git = ["git", "-C", str(repo), "-c", "user.email=t@t", "-c", "user.name=t"]
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "code"]):
        subprocess.run([*git, *args], check=True, capture_output=True)

    def limited(*args, **kwargs):  # git itself under the limit; SIGXFSZ kills it mid-write, as it would a trial's
        return real_run(*args, preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (1, 1)), **kwargs)

    real_run, stale = subprocess.run, lambda: os.utime(repo / "harness" / "code.py", (0, 0))  # git status refreshes
    stale()
    limited(["git", "status", "--porcelain"], cwd=repo, capture_output=True)
    assert (repo / ".git" / "index.lock").exists()  # the limit bites: a plain git status leaves its lock behind
    (repo / ".git" / "index.lock").unlink()
    stale()
    monkeypatch.setattr(provenance, "REPOSITORY", repo)
    monkeypatch.setattr(provenance.subprocess, "run", limited)
    provenance.code_commit.cache_clear()
    try:
        commit = provenance.code_commit()
        assert commit != "unknown" and not commit.endswith("-dirty")
    finally:
        provenance.code_commit.cache_clear()
    assert not (repo / ".git" / "index.lock").exists()
    monkeypatch.undo()
    subprocess.run([*git, "commit", "-qm", "next", "--allow-empty"], check=True, capture_output=True)


def test_provenance_reads_git_without_its_index_lock(monkeypatch):
    from harness.run import provenance

    seen = []

    def run(command, **kwargs):
        seen.append(command)
        return subprocess.CompletedProcess(command, 0, "", "")

    monkeypatch.setattr(provenance.subprocess, "run", run)
    provenance.code_commit.cache_clear()
    provenance.code_commit()
    provenance.code_commit.cache_clear()
    assert seen and all(command[:2] == ["git", "--no-optional-locks"] for command in seen)


def test_replay_names_its_output_from_the_trials_place_not_its_meta(copy, tmp_path):
    root, folder = copy
    manifest = json.loads((folder / "manifest.json").read_text())
    _rewrite_manifest(folder, profile="../../..")
    result = _cli("replay", folder, "--targets", "1")
    assert result.returncode == 2 and "its place in the store" in result.stderr and "Traceback" not in result.stderr
    _rewrite_manifest(folder, profile=manifest["profile"])
    bad = _cli("replay", folder, "--fps", "0")
    assert bad.returncode == 2 and "--fps must be >= 1" in bad.stderr


def test_a_second_tune_process_on_one_study_is_refused_naming_the_holder(tmp_path):
    from harness.store import exclusive

    with exclusive(tmp_path / "ddpg" / ".lock", "the ddpg study"):
        with pytest.raises(StoreError, match=r"the ddpg study is in use by process \d+"):
            with exclusive(tmp_path / "ddpg" / ".lock", "the ddpg study"):
                pass
    with exclusive(tmp_path / "ddpg" / ".lock", "the ddpg study"):  # released: free again
        pass


def test_a_name_held_by_a_started_trial_of_another_configuration_is_refused_before_training(tmp_path):
    from harness.store import STARTED, check_same_config, write_json

    first, second = tiny_config("train.episodes=4"), tiny_config("train.episodes=4", "learner.batch_size=8")
    folder = tmp_path / "smoke" / "ddpg" / "seed_0"
    write_json(folder / STARTED, first.to_dict())  # the first run is training there
    check_same_config(tmp_path, "smoke", first.to_dict())
    with pytest.raises(StoreError, match="has started training"):
        check_same_config(tmp_path, "smoke", second.to_dict())


def test_verify_and_watch_say_so_in_one_line_when_there_is_nothing(tmp_path):
    for command in ("verify", "watch"):
        result = _cli(command, "--profile", "nothing_here", "--root", tmp_path)
        assert result.returncode == 2 and result.stderr.splitlines()[-1].startswith("error: no profile and no trials")
    empty = _cli("verify", "--profile", "smoke", "--root", tmp_path)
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
    result = _cli("run", "--profile", "smoke", "--name", "x" * 300, "--dry-run")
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
        result = _cli(*step, "--root", root, *(["--no-progress"] if step[0] == "run" else []))
        assert result.returncode == 0, (step[0], result.stderr[-2000:])
        if step[0] == "report":
            assert "skipped section quick_ablations" in result.stdout and "updated" in result.stdout
    scenes = _cli("scenes", "--out", root / "figures")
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
    result = _cli("aggregate", "--profile", "smoke", "--root", small_store, "--out", blocker)
    assert result.returncode == 2 and result.stderr.startswith("error:") and "Traceback" not in result.stderr


@pytest.mark.parametrize(
    ("label", "says"),
    [("| injected | row", "is not up to 40"), ("x" * 41, "is not up to 40"), ("Better DDPG", "keeps its own label")],
)
def test_a_stored_label_is_display_text_or_refused(copy, label, says):
    """A label read from meta.json is checked before it is shown: no Markdown, bounded, never a built-in's."""
    from harness.analysis.results import Results
    from harness.store import read_json, write_json, write_manifest

    root, folder = copy
    write_json(folder / "meta.json", read_json(folder / "meta.json") | {"label": label})
    write_manifest(folder)
    with pytest.raises(StoreError, match=says):
        Results.open(root, "smoke")


def test_labels_are_shown_once_set_and_never_relabelled():
    from harness.cast import label, show_as

    show_as("someone_elses_learner", "Someone else (v2)")
    assert label("someone_elses_learner") == "Someone else (v2)" and label("ddpg_single") == "DDPG-Single"
    show_as("someone_elses_learner", "Someone else (v2)")  # the same label again (another seed's meta)
    with pytest.raises(ValueError, match="labelled both"):
        show_as("someone_elses_learner", "Another")
