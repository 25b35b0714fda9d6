"""harness.run.replay: a replay's default name comes from its trial's place in the store, not from its files."""

import json

from harness_helpers import (
    harness_cli,
    rewrite_manifest,
)


def test_replay_names_its_output_from_the_trials_place_not_its_meta(copy, tmp_path):
    root, folder = copy
    manifest = json.loads((folder / "manifest.json").read_text())
    rewrite_manifest(folder, profile="../../..")
    result = harness_cli("replay", folder, "--targets", "1")
    assert result.returncode == 2 and "its place in the store" in result.stderr and "Traceback" not in result.stderr
    rewrite_manifest(folder, profile=manifest["profile"])
    bad = harness_cli("replay", folder, "--fps", "0")
    assert bad.returncode == 2 and "--fps must be >= 1" in bad.stderr
