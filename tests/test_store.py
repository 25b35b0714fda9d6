"""harness.store: atomic writes (a killed or failed write never leaves a half-written file that looks complete), and
the readers' checks (a manifest checks every file and row of a trial; nothing tampered, mixed or out of range reaches a
table)."""

import json
import os
import shutil

import pandas as pd
import pytest
from harness_helpers import copied_store, fake_trial, rewrite_manifest, tiny_config

from harness.store import (
    StoreError,
    completed_trials,
    is_complete,
    load_tables,
    verify_trial,
    write_json,
    write_table,
    write_torch,
)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "meta.json"
    write_json(path, {"status": "running"})

    def broken_dumps(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(json, "dumps", broken_dumps)
    with pytest.raises(RuntimeError):
        write_json(path, {"status": "complete"})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"status": "running"}
    assert [p.name for p in tmp_path.iterdir()] == ["meta.json"]


def test_tables_and_torch_files_are_written_whole(tmp_path):
    frame = pd.DataFrame({"episode": [1, 2], "success": [False, True]})
    write_table(tmp_path / "t.parquet", frame)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "t.parquet"), frame)
    write_torch(tmp_path / "c.pt", {"a": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pt", "t.parquet"]


def test_only_trials_with_a_manifest_count(tmp_path):
    for seed, status in ((0, "complete"), (1, "running")):
        folder = tmp_path / "smoke" / "maddpg" / f"seed_{seed}"
        meta = {"algo": "maddpg", "seed": seed, "status": status, "profile": "smoke", "config": {}}
        if status == "complete":
            fake_trial(folder, meta, pd.DataFrame({"episode": [1], "success": [True]}))
        else:
            write_json(folder / "meta.json", meta)
            write_table(folder / "episodes.parquet", pd.DataFrame({"episode": [1], "success": [False]}))
    assert is_complete(tmp_path / "smoke/maddpg/seed_0") and not is_complete(tmp_path / "smoke/maddpg/seed_1")
    assert [(a, s) for a, s, _ in completed_trials(tmp_path, "smoke")] == [("maddpg", 0)]
    table = load_tables(tmp_path, "smoke", "episodes")
    assert list(table.columns) == ["episode", "success", "algo", "seed"] and len(table) == 1
    with pytest.raises(FileNotFoundError, match="no complete trials"):
        load_tables(tmp_path, "quick", "episodes")


def test_one_aggregate_of_the_paper_store_hashes_each_of_its_files_once(tmp_path, monkeypatch):
    """Every reader verifies the trials it opens, so one ``aggregate`` opens each trial several times: the manifest's
    hashes are computed once per file and process (a trial is verified again only if a file of it changed)."""
    import harness.store as store
    from harness.__main__ import main

    hashed = []
    sha256 = store._sha256
    monkeypatch.setattr(store, "_VERIFIED", {})
    monkeypatch.setattr(store, "_sha256", lambda path: hashed.append(path) or sha256(path))
    assert main(["aggregate", "--profile", "paper", "--out", str(tmp_path)]) == 0
    manifests = sorted((store.RUNS_DIR / "paper").glob(f"*/seed_*/{store.MANIFEST}"))
    listed = [m.parent / name for m in manifests for name in json.loads(m.read_text())["files"]]
    trial_files = [p for p in hashed if p.parent != tmp_path]  # the set's stamp hashes the tables it wrote, once each
    assert len(manifests) >= 50 and sorted(trial_files) == sorted(listed)
    assert sorted(p.name for p in hashed if p.parent == tmp_path) == sorted(
        json.loads((tmp_path / "paper.tables.json").read_text())["files"]
    )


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

    root, folder = copied_store(small_store, tmp_path)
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

    root, _ = copied_store(small_store, tmp_path)
    other = tiny_config("train.episodes=4", "learner.batch_size=8")
    assert run("ddpg_single", 2, other, trial_dir(root, "smoke", "ddpg_single", 2)) == "complete"
    with pytest.raises(StoreError, match=r"2 configurations.*differ in learner\.batch_size"):
        write_tables(root, "smoke", tmp_path / "tables")
    assert write_tables(small_store, "smoke", tmp_path / "clean")  # the untouched store still aggregates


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


def test_a_hard_linked_lock_is_refused_before_anything_is_written_to_it(copy, tmp_path):
    """Round-3 attack 10: ``O_NOFOLLOW`` stops a symbolic link only; a hard link to a file elsewhere was truncated and
    given a pid. Now a lock with a second link is refused before it is written."""
    from harness.run.group import run_group

    root, folder = copy
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    (folder / ".lock").unlink(missing_ok=True)
    os.link(victim, folder / ".lock")
    with pytest.raises(StoreError, match="no other hard link"):
        run_group("ddpg_single", [0], tiny_config("train.episodes=4"), [folder])
    assert victim.read_text() == "keep me"


def test_a_lock_is_removed_when_released_and_still_excludes_while_held(tmp_path):
    from harness.store import Busy, exclusive

    path = tmp_path / "run" / ".lock"
    with exclusive(path, "the run"):
        assert path.read_text() == str(os.getpid())
        with pytest.raises(Busy, match=f"the run is in use by process {os.getpid()}"):
            with exclusive(path, "the run"):
                pass
    assert not path.exists()  # a finished run leaves no lock file behind
    with exclusive(path, "the run"):
        assert path.exists()


@pytest.mark.parametrize(
    "tamper",
    ["empty_files", "listed_outside", "listed_device", "rows_wrong", "file_deleted", "truncated_rows", "folder_link"],
)
def test_a_manifest_checks_every_file_a_trial_has_and_its_rows(copy, tmp_path, tamper):
    root, folder = copy
    manifest = json.loads((folder / "manifest.json").read_text())
    if tamper == "empty_files":
        rewrite_manifest(folder, files={})
    elif tamper == "listed_outside":
        rewrite_manifest(folder, files={**manifest["files"], "../../../../etc/hostname": "0" * 64})
    elif tamper == "listed_device":
        rewrite_manifest(folder, files={**manifest["files"], "/dev/zero": "0" * 64})
    elif tamper == "rows_wrong":
        rewrite_manifest(folder, rows={**manifest["rows"], "episodes": manifest["rows"]["episodes"] + 1})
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
        ("evals", "text", "7.5", "success_rate is not a numeric column"),  # round-3 attack 11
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
    elif column == "text":
        frame["success_rate"] = frame["success_rate"].astype(str).where(frame.index < frame.index[-1], value)
    else:
        frame.loc[frame.index[-1], column] = value
    write_table(folder / f"{table}.parquet", frame)
    write_manifest(folder)  # the careful forger: the manifest matches the edited file
    with pytest.raises(StoreError, match=says):
        load_tables(root, "smoke", table)


def test_a_name_held_by_a_started_trial_of_another_configuration_is_refused_before_training(tmp_path):
    from harness.store import STARTED, check_same_config, write_json

    first, second = tiny_config("train.episodes=4"), tiny_config("train.episodes=4", "learner.batch_size=8")
    folder = tmp_path / "smoke" / "ddpg" / "seed_0"
    write_json(folder / STARTED, first.to_dict())  # the first run is training there
    check_same_config(tmp_path, "smoke", first.to_dict())
    with pytest.raises(StoreError, match="has started training"):
        check_same_config(tmp_path, "smoke", second.to_dict())


def test_a_seed_folder_in_non_canonical_form_is_refused_not_counted_twice(copy):
    """Round-3 attack 12: ``seed_00`` beside ``seed_0`` (manifest seed "00") was counted as a second seed 0."""
    from harness.store import completed_trials

    root, folder = copy
    twin = folder.parent / "seed_00"
    shutil.copytree(folder, twin)
    rewrite_manifest(twin, seed="00")
    with pytest.raises(StoreError, match=r"seed_00: a seed folder is named seed_<n> with n in canonical form \(seed_0\)"):
        completed_trials(root, "smoke")


def test_a_boolean_is_not_a_layer_width():
    """Round-3 attack 19: ``hidden_sizes = [16, true]`` was accepted as a layer of width 1."""
    from algorithms import LearnerConfig

    with pytest.raises(ValueError, match=r"hidden_sizes=\(16, True\): needs positive int widths"):
        LearnerConfig(hidden_sizes=(16, True))


def test_a_recorded_budget_of_a_hundred_billion_episodes_is_refused_not_counted(copy):
    """Round-3 attack 14: ``episodes = 10**11, eval_every = 1`` in meta.json made the row check build a set of 10^11
    numbers (a MemoryError, else the OOM killer); the count is now arithmetic and the budget bounded."""
    from harness.store import read_json, verify_trial, write_json, write_manifest

    _, folder = copy
    meta = read_json(folder / "meta.json")
    meta["config"]["train"] |= {"episodes": 10**11, "eval_every": 1}
    write_json(folder / "meta.json", meta)
    with pytest.raises(StoreError, match="its config has no readable train budget"):
        write_manifest(folder)
        verify_trial(folder)


@pytest.mark.parametrize("plant", ["sparse", "fifo", "device_link"])
def test_every_json_read_is_bounded_and_of_plain_files_only(tmp_path, plant):
    """Round-3 attack 13: a sparse 100 GB manifest.json, a link to /dev/zero or a FIFO gave MemoryError tracebacks or
    hung ``watch``; each is now one StoreError, at once."""
    from harness.store import read_json

    path = tmp_path / "manifest.json"
    if plant == "sparse":
        with open(path, "wb") as handle:
            handle.truncate(100 * 2**30)
    elif plant == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    with pytest.raises(StoreError, match="over the|not a plain file|cannot be read as a plain file"):
        read_json(path)


def test_the_keys_a_refusal_names_are_only_those_that_differ():
    """Round-3 attack 15 (its message): JSON lists against the config's tuples were named as differing."""
    from harness.store import differing_keys

    config = tiny_config().to_dict()
    stored = json.loads(json.dumps(config)) | {"learner": {**json.loads(json.dumps(config["learner"])), "gamma": 0.5}}
    assert differing_keys(stored, config) == ["learner.gamma"]


def test_aggregate_into_a_root_whose_tables_folder_is_a_link_writes_nothing_through_it(small_store, tmp_path):
    """Round-3 attack 1: ``S/tables`` a link to another tables folder (the committed one) had its tables rewritten
    from a scratch store. Now the write is refused at the linked folder and the other folder is untouched."""
    from harness.analysis.tables import write_tables

    root, _ = copied_store(small_store, tmp_path)
    elsewhere = tmp_path / "committed-tables"
    elsewhere.mkdir()
    (elsewhere / "smoke_final.csv").write_text("keep me")
    (tmp_path / "s2").mkdir()
    (tmp_path / "s2" / "tables").symlink_to(elsewhere)
    with pytest.raises(StoreError, match="is a symbolic link: nothing is written through a link"):
        write_tables(root, "smoke", tmp_path / "s2" / "tables")
    assert [p.name for p in elsewhere.iterdir()] == ["smoke_final.csv"] and (
        elsewhere / "smoke_final.csv"
    ).read_text() == "keep me"


def test_report_out_with_a_planted_readme_link_leaves_its_target_alone(tmp_path):
    """Round-3 attack 2: ``report --out D`` copied README.md through a link planted at ``D/README.md``. Now the copy
    is refused in one line (exit 2) and the link's target keeps its bytes."""
    from harness.__main__ import main

    victim = tmp_path / "v"
    victim.write_text("keep")
    out = tmp_path / "o"
    out.mkdir()
    (out / "README.md").symlink_to(victim)
    assert main(["report", "--profile", "smoke", "--out", str(out)]) == 2
    assert victim.read_text() == "keep"


def test_a_figure_is_never_written_through_a_planted_link_nor_left_half_written_by_a_full_disk(tmp_path):
    """Round-3 attacks 5 and 9: ``savefig`` wrote through a link planted at a figure's path, and a full disk left the
    old PNG truncated. Now a figure goes through the one writer: the link is refused, and a write that fails leaves
    the old file whole."""
    from harness_helpers import file_size_limit

    from harness.images import plt, save_figure

    out = tmp_path / "figures"
    out.mkdir()
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"keep")
    (out / "fig.png").symlink_to(victim)
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    with pytest.raises(StoreError, match="symbolic link"):
        save_figure(fig, out, "fig")
    assert victim.read_bytes() == b"keep"
    (out / "fig.png").unlink()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    save_figure(fig, out, "fig")
    whole = (out / "fig.png").read_bytes()
    fig, ax = plt.subplots()
    ax.imshow(__import__("numpy").random.default_rng(0).random((400, 400)))
    with file_size_limit(len(whole) + 100), pytest.raises(OSError):
        save_figure(fig, out, "fig")
    assert (out / "fig.png").read_bytes() == whole and not list(out.glob(".*.tmp"))


def test_a_file_with_another_hard_link_is_never_written_over(tmp_path):
    from harness.store import write_text

    victim = tmp_path / "victim.md"
    victim.write_text("keep")
    os.link(victim, tmp_path / "table.md")
    with pytest.raises(StoreError, match="another hard link"):
        write_text(tmp_path / "table.md", "new")
    assert victim.read_text() == "keep"


def test_two_runs_of_one_name_with_different_configurations_refuse_before_either_trains(tmp_path):
    """Round-3 attack 15: two ``run``s started at once under one name with different configurations both trained
    (each checked the store before the other had written anything). Now the first records the name's configuration
    under one lock per run name, and the second is refused before any of its trials starts, naming only the key
    that differs."""
    from harness.run.sweep import plan, run_sweep
    from harness.store import claim_run_name

    first, second = tiny_config("train.episodes=4"), tiny_config("train.episodes=4", "learner.batch_size=8")
    claim_run_name(tmp_path, "smoke", first.to_dict())  # the first run, its trials queued but not yet started
    with pytest.raises(StoreError, match=r"being trained with another configuration \(they differ in learner\.batch_size\)"):
        run_sweep(second, plan(second, ["ddpg_single"], [0], tmp_path), jobs=1, show_progress=False)
    assert not (tmp_path / "smoke" / "ddpg_single").exists()
    assert run_sweep(first, plan(first, ["ddpg_single"], [0], tmp_path), jobs=1, show_progress=False).ok


def test_a_report_is_never_built_from_a_half_finished_aggregate(small_store, tmp_path):
    """Round-3 attack 18: SIGKILL during ``aggregate`` left a new ``final`` beside the old ``claims`` and ``headline``,
    and ``report`` used the mix. Now a set of tables is published with a stamp written last, and a set whose files do
    not match it is refused."""
    from harness.analysis.tables import write_tables
    from harness.store import check_set

    tables = tmp_path / "tables"
    paths = write_tables(small_store, "smoke", tables)
    assert paths[-1].name == "smoke.tables.json"
    check_set(tables, "smoke")
    (tables / "smoke_final.csv").write_text("a newer final, written before the kill\n")
    with pytest.raises(StoreError, match="not the table its set's stamp lists"):
        check_set(tables, "smoke")
    (tables / "smoke.tables.json").unlink()
    with pytest.raises(StoreError, match="no stamp"):
        check_set(tables, "smoke")
