"""Atomic writes: a killed or failed write never leaves a half-written file that looks complete."""

import json

import pandas as pd
import pytest
from harness_helpers import fake_trial

from harness.store import completed_trials, is_complete, load_tables, write_json, write_table, write_torch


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
    assert len(manifests) >= 50 and sorted(hashed) == sorted(listed)
