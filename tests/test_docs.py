"""The numbers that paper_repro.md quotes about the task are the ones in the committed results."""

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_paper_repro_quotes_the_committed_env_report():
    report = json.loads((ROOT / "results/reference/env_report.json").read_text())
    doc = (ROOT / "paper_repro.md").read_text()
    r_min, r_max = report["reachable_radius_m"]
    scripted = report["scripted_ik"]
    kin = scripted["kinematic"]
    expected = [
        f"| {r_min:.3f} m to {r_max:.3f} m |",
        f"| {100 * report['literal_box_unreachable_fraction']:.1f}% |",
        f"{kin['episodes']} seeded reachable targets: success | {100 * kin['success_rate']:.1f}% |",
        f"| {kin['steps_to_success_median']:.0f} / {kin['steps_to_success_p99']:.0f} / {kin['steps_to_success_max']} |",
        f"at most {kin['steps_to_success_max']} steps",
        f"{scripted['dynamic']['episodes']} targets: success | {100 * scripted['dynamic']['success_rate']:.1f}% |",
        f"{scripted['kinematic_literal_box']['episodes']} targets: success | {100 * scripted['kinematic_literal_box']['success_rate']:.1f}% |",
        f"reaches {100 * scripted['kinematic_literal_box']['success_rate']:.1f}% there",
    ]
    missing = [text for text in expected if text not in doc]
    assert not missing, f"paper_repro.md does not match results/reference/env_report.json: {missing}"
    assert report["config"]["max_episode_steps"] == 100 and "episode length 100" in doc


def test_generated_sections_of_the_docs_match_the_committed_tables():
    import re

    from harness.report import replace_section, section_builders

    tables = ROOT / "results/tables"
    builders = {}
    for profile in sorted({p.name.split("_final.csv")[0] for p in tables.glob("*_final.csv")}):
        builders.update(section_builders(tables, profile))
    for doc in ("README.md", "paper_repro.md"):
        text = (ROOT / doc).read_text()
        for name in re.findall(r"<!-- BEGIN generated:(\w+) -->", text):
            assert name in builders, f"{doc}: generated section {name} has no committed tables"
            assert replace_section(text, name, builders[name]()) == text, f"{doc}: section {name} is stale; run make tables"


def test_replace_section_refuses_missing_markers():
    import pytest

    from harness.report import replace_section

    assert replace_section("a\n<!-- BEGIN generated:x -->\nold\n<!-- END generated:x -->\nb", "x", "new") == (
        "a\n<!-- BEGIN generated:x -->\nnew\n<!-- END generated:x -->\nb"
    )
    with pytest.raises(ValueError, match="no generated section 'y'"):
        replace_section("text", "y", "new")
