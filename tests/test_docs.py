"""The numbers that paper_repro.md quotes about the task are the ones in the committed results."""

import json
from pathlib import Path

import pytest

from harness import paper_tuned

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
        f"{scripted['kinematic_literal_box']['episodes']} targets: success | "
        f"{100 * scripted['kinematic_literal_box']['success_rate']:.1f}% |",
        f"reaches {100 * scripted['kinematic_literal_box']['success_rate']:.1f}% there",
    ]
    missing = [text for text in expected if text not in doc]
    assert not missing, f"paper_repro.md does not match results/reference/env_report.json: {missing}"
    assert report["config"]["max_episode_steps"] == 100 and "episode length 100" in doc


def test_generated_sections_of_the_docs_match_the_committed_tables():
    import re

    from harness.analysis.report import replace_section, section_builders

    tables = ROOT / "results/tables"
    builders = {}
    for profile in sorted({p.name.split("_final.csv")[0] for p in tables.glob("*_final.csv")}):
        builders.update(section_builders(tables, profile))
    for doc in ("README.md", "paper_repro.md"):
        text = (ROOT / doc).read_text()
        for name in re.findall(r"<!-- BEGIN generated:(\w+) -->", text):
            assert name in builders, f"{doc}: generated section {name} has no committed tables"
            assert replace_section(text, name, builders[name]()) == text, f"{doc}: section {name} is stale; run make tables"


def test_committed_tables_match_the_committed_runs(tmp_path):
    """Every profile's tables regenerate byte for byte from results/runs (tolerance tables, which roll policies out,
    aside): a trial committed without rerunning ``make tables`` fails here. Mid-sweep, a trial that has landed but is
    not yet aggregated fails it too, on purpose."""
    import filecmp

    from harness.analysis.tables import write_tables

    tables = ROOT / "results/tables"
    for profile in sorted({p.name.split("_final.csv")[0] for p in tables.glob("*_final.csv")} - set(READINGS)):
        paths = write_tables(ROOT / "results/runs", profile, tmp_path / profile)
        stale = [p.name for p in paths if not filecmp.cmp(p, tables / p.name, shallow=False)]
        assert not stale, f"{stale} differ from results/runs; run make tables PROFILE={profile}"


def test_committed_sensitivity_table_matches_the_committed_runs(tmp_path):
    from harness.analysis.studies import write_sensitivity

    paths = write_sensitivity(ROOT / "results/runs", tmp_path)
    stale = [p.name for p in paths if p.read_text() != (ROOT / "results/tables" / p.name).read_text()]
    assert not stale, f"{stale} differ from results/runs; run python -m harness sensitivity"


PREREGISTERED_SECTIONS = {"tuning_preregistration", "paper_tuned_preregistration", "tuned_ablations_preregistration"}
"""Pre-registration texts, kept as committed: they state the rules of their time in those rules' own words."""
RULE_COLUMN = "magnitude (pre-registered rule)"


def _without_the_preregistered_rules_column(section: str) -> str:
    """A section with the cells of every table column labelled as the pre-registered rule's blanked, and the table note
    that names that rule's words left out."""
    from harness.analysis.tuned_reading import PRIMARY_NOTE

    lines, blank = [], None
    for line in section.replace(PRIMARY_NOTE.format(alpha=paper_tuned.ALPHA), "").splitlines():
        cells = line.split("|")
        if RULE_COLUMN in cells[1:-1] or any(c.strip() == RULE_COLUMN for c in cells):
            blank = [c.strip() for c in cells].index(RULE_COLUMN)
        elif not line.startswith("|"):
            blank = None
        elif blank is not None and len(cells) > blank:
            cells[blank] = " "
        lines.append("|".join(cells))
    return "\n".join(lines)


def test_no_generated_section_calls_a_result_reproduced_outside_the_preregistered_rules_column():
    """Outside the pre-registration texts and the column labelled as the pre-registered rule's, the documents read every
    result in the two-sided words, whose only word of agreement is "consistent with the paper's": the one-sided
    "reproduced" and "within CI" appear nowhere. The verdict-words section quotes the rule's words to say where they
    differ, and is itself labelled so."""
    import re

    for doc in ("README.md", "paper_repro.md"):
        text = (ROOT / doc).read_text()
        for name, section in re.findall(r"<!-- BEGIN generated:(\w+) -->(.*?)<!-- END generated:\1 -->", text, flags=re.S):
            if name in PREREGISTERED_SECTIONS | {"verdict_words"}:
                continue
            said = _without_the_preregistered_rules_column(section)
            assert not re.search(r"reproduced|within CI", said, flags=re.I), f"{doc}: section {name}"


def test_the_rules_column_is_blanked_and_only_it():
    table = f"| id | {RULE_COLUMN} | verdict |\n|---|---|---|\n| P1 | reproduced | larger |\n\nreproduced"
    assert _without_the_preregistered_rules_column(table).splitlines()[2] == "| P1 | | larger |"
    assert _without_the_preregistered_rules_column(table).endswith("reproduced")  # text after the table is kept


READINGS = (paper_tuned.NAME,)
"""Tables and figures of runs joined by a pre-registered reading, not of one profile: their own test regenerates them
(tests/test_paper_tuned.py)."""
FIGURED = sorted(
    name
    for name in (p.name.removesuffix("_fig5_success_rate.png") for p in (ROOT / "figures").glob("*_fig5_success_rate.png"))
    if name not in READINGS
)
"""The profiles with committed figures 5-9; ``paper``'s take minutes to draw (20,000 episodes of bootstrap bands)."""


@pytest.mark.parametrize("profile", [pytest.param(p, marks=pytest.mark.slow) if p == "paper" else p for p in FIGURED])
def test_committed_figures_regenerate_byte_for_byte(tmp_path, profile):
    """make figures writes the committed files again, byte for byte, on a CPU kind where that was checked (PNG and
    PDF; the scene renders and the animations come from the simulator and are not among these)."""
    import filecmp

    from harness_helpers import skip_unless_figure_bytes_checked_here

    from harness.analysis.figures import write_figures

    skip_unless_figure_bytes_checked_here()
    paths = write_figures(ROOT / "results/runs", profile, tmp_path)
    assert len(paths) >= 10 and {"smoke", "quick", "paper"} <= set(FIGURED)
    stale = [p.name for p in paths if not filecmp.cmp(p, ROOT / "figures" / p.name, shallow=False)]
    assert not stale, f"{stale} differ from the committed figures; run make figures PROFILE={profile}"


REGENERATING = (
    "tests/test_docs.py::test_generated_sections_of_the_docs_match_the_committed_tables",
    "tests/test_docs.py::test_committed_tables_match_the_committed_runs",
    "tests/test_docs.py::test_committed_sensitivity_table_matches_the_committed_runs",
    "tests/test_docs.py::test_committed_figures_regenerate_byte_for_byte[smoke]",
    "tests/test_tuning.py::test_the_committed_tuning_tables_are_those_of_the_committed_studies",
    "tests/test_paper_tuned.py::test_the_committed_reading_regenerates_byte_for_byte_from_the_store",
    "tests/test_tuned_ablations.py::test_the_committed_reading_regenerates_byte_for_byte_from_the_store",
)
WITHOUT_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"


def test_committed_tables_regenerate_without_numpys_avx512_paths():
    """The tests that regenerate committed tables, figures and doc sections pass with numpy's AVX-512 kernels turned off (as
    on an AVX2 machine; harmless there): an AVX-512 machine catches a CPU-dependent digit before an AMD user does.
    Tables that roll policies out with torch are keyed by CPU kind instead and are not among these."""
    import os
    import subprocess
    import sys

    env = os.environ | {"NPY_DISABLE_CPU_FEATURES": WITHOUT_AVX512}
    probe = "from numpy._core._multiarray_umath import __cpu_features__ as f; print(f['X86_V4'])"
    assert subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True).stdout.strip() == "False"
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *REGENERATING]
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:]


def test_replace_section_refuses_missing_markers():
    import pytest

    from harness.analysis.report import replace_section

    assert replace_section("a\n<!-- BEGIN generated:x -->\nold\n<!-- END generated:x -->\nb", "x", "new") == (
        "a\n<!-- BEGIN generated:x -->\nnew\n<!-- END generated:x -->\nb"
    )
    with pytest.raises(ValueError, match="no generated section 'y'"):
        replace_section("text", "y", "new")


def test_sweep_status_counts_the_complete_trials_and_the_compute_left(tmp_path):
    from harness_helpers import fake_trial

    from harness.analysis.report import sweep_status_section
    from harness.store import write_json

    for algo, seed, wall, status, stack in (
        ("cd_maddpg", 0, 600.0, "complete", 1),
        ("cd_maddpg", 1, 1800.0, "complete", 1),
        ("ddpg", 0, 7200.0, "complete", 1),
        ("ddpg", 1, 1.0, "running", 1),
        ("ddpg_single", 0, 9000.0, "complete", 1),  # once an algorithm has stacked trials, only they are timed
        ("ddpg_single", 1, 3600.0, "complete", 3),  # a group of 3 that took an hour: 20 min a trial
        ("maddpg", 0, 1800.0, "complete", 2),  # a group of 2 costs its slower seed's hour: 30 min a trial
        ("maddpg", 1, 3600.0, "complete", 2),
    ):
        folder = tmp_path / "smoke" / algo / f"seed_{seed}"
        meta = {"algo": algo, "seed": seed, "status": status, "wall_time_s": wall, "profile": "smoke", "config": {}}
        grouped = {"stack": stack, "stack_seeds": [0, 1] if algo == "maddpg" else [1, 2, 3]} if stack > 1 else {}
        if status == "complete":
            fake_trial(folder, meta | grouped)
        else:
            write_json(folder / "meta.json", meta | grouped)
    text = sweep_status_section(tmp_path, "smoke", seeds=3)
    assert "| CD-MADDPG | 2 | 0, 1 | 20 | 1 |" in text  # median of 10 and 30 min
    assert "| DDPG | 1 | 0 | 120 | 2 |" in text  # the unfinished trial is neither counted nor timed
    assert "| random | 0 | - | - | 3 |" in text
    assert "| DDPG-Single | 2 | 0, 1 | 20 | 1 |" in text and "DDPG-Single (K = 3), MADDPG (K = 2)." in text
    assert "| MADDPG | 2 | 0, 1 | 30 | 1 |" in text
    # 1 x 20 min + 2 x 120 min + 1 x 20 min + 1 x 30 min = 5.17 h; random has nothing to time
    assert "Left: 8 trials, at the median costs above about 5.2 h of one core, 2.6 h with `--jobs 2` (not counting random" in text
    assert "The whole sweep" not in text  # random has no trial to time yet
    empty = sweep_status_section(tmp_path / "empty", "smoke", seeds=3)
    assert "Left: 15 trials (none complete yet to time)." in empty and "The whole sweep" not in empty
    folder = tmp_path / "smoke" / "random" / "seed_0"
    fake_trial(folder, {"algo": "random", "seed": 0, "wall_time_s": 60.0, "profile": "smoke", "config": {}})
    # 3 x (20 + 120 + 20 + 30 + 1) min = 9.55 h
    assert "The whole sweep (3 seeds of each) at these costs: 9.6 h of one core, 4.8 h with `--jobs 2`." in (
        sweep_status_section(tmp_path, "smoke", seeds=3)
    )


def test_committed_env_report_matches_todays_code(tmp_path):
    """The task report regenerates from today's code (counts exactly, means to 1e-9: CPU kinds round differently)."""
    import math
    import subprocess
    import sys

    out = tmp_path / "env_report.json"
    subprocess.run([sys.executable, "-m", "harness", "env-report", "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
    fresh, committed = json.loads(out.read_text()), json.loads((ROOT / "results/reference/env_report.json").read_text())

    def differences(a, b, path=""):
        if isinstance(a, dict):
            keys = (set(a) | set(b)) - {"wall_time_s", "host"}
            return [d for k in sorted(keys) for d in differences(a.get(k), b.get(k), f"{path}.{k}")]
        if isinstance(a, float) and isinstance(b, float):
            return [] if math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12) else [f"{path}: {a} != {b}"]
        return [] if a == b else [f"{path}: {a} != {b}"]

    stale = differences(fresh, committed)
    assert not stale, f"results/reference/env_report.json is stale ({stale}); run make reproduce or python -m harness env-report"


@pytest.mark.slow
@pytest.mark.parametrize(
    "profile", sorted(p.name.split("_tolerance.csv")[0] for p in (ROOT / "results/tables").glob("*_tolerance.csv"))
)
def test_committed_tolerance_tables_match_the_committed_policies(tmp_path, profile):
    """The tolerance tables roll the committed final policies out again (minutes per profile: the slow suite). On
    another CPU kind than the one that last regenerated a table, a policy's rollout can end differently on a target."""
    import filecmp

    from harness.run.tolerance import write_tolerance_table

    path = write_tolerance_table(ROOT / "results/runs", profile, tmp_path)
    assert filecmp.cmp(path, ROOT / "results/tables" / path.name, shallow=False), f"run make tables PROFILE={profile}"
