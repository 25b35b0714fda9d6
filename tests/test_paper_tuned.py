"""The `paper_tuned` pre-registration (harness/paper_tuned.py): its generated text is its data, the tuning study's
protocol it builds on is as committed, its power statement and cost estimate read only what was committed before
it, and its runs are the selected configurations at the paper's budget."""

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness import paper_tuned as plan
from harness.analysis import verdict, words
from harness.analysis.stats import holm

ROOT = Path(__file__).resolve().parents[1]
TABLES = ROOT / "results" / "tables"
PROTOCOL_SHA256 = "6f5006ce70b60d357c9fd09ea7d71b6dc922eca2aabb72dd05a808230d54c7b0"


def test_the_tuning_protocol_is_exactly_as_committed_before_its_first_trial():
    """harness/protocol.py's single commit is the tuning study's evidence: any edit, even of a comment, fails here."""
    assert hashlib.sha256((ROOT / "harness" / "protocol.py").read_bytes()).hexdigest() == PROTOCOL_SHA256
    log = subprocess.run(["git", "log", "--format=%h", "--", "harness/protocol.py"], cwd=ROOT, capture_output=True, text=True)
    assert log.returncode != 0 or len(log.stdout.split()) <= 1, "harness/protocol.py has been edited after its commit"


def test_the_preregistration_section_in_paper_repro_is_generated_from_its_data():
    from harness.analysis.report import replace_section

    text = (ROOT / "paper_repro.md").read_text()
    assert replace_section(text, "paper_tuned_preregistration", verdict.preregistration_section(TABLES)) == text
    for question in plan.QUESTIONS:
        assert f"**{question.id}**: {question.says}" in text
    assert plan.DIVERGENCE in text and plan.WORSE_THAN_DEFAULT in text and plan.SCHEDULES in text


def test_the_power_statement_reads_the_five_committed_heldout_seeds_only():
    power = verdict.power_table(ROOT / "results" / "runs", TABLES)
    assert list(power.question) == [q.id for q in plan.QUESTIONS]
    assert set(power.seeds_read) == {len(plan.POWER_SPREADS)} == {5}
    assert (power.detectable_holm > power.detectable).all()  # Holm's strictest level needs a larger difference
    p1 = power.set_index("question").loc["P1"]
    assert 0.3 < p1.detectable < 0.6  # the rough figure (39 points with normal quantiles), t quantiles above it


def test_the_cost_estimate_sizes_groups_to_a_session():
    costs = verdict.cost_table(ROOT / "results" / "runs", TABLES)
    assert set(costs.algo) == set(plan.ALGORITHMS)
    assert (costs.core_hours_per_seed <= costs.upper_bound_per_seed).all()
    assert (costs.group_size * verdict.MARGIN * costs.core_hours_per_seed <= verdict.SESSION_H).all()
    assert costs.core_hours.sum() == pytest.approx(len(plan.SEEDS) * costs.core_hours_per_seed.sum())


def test_the_runs_are_the_selected_configurations_at_the_papers_budget():
    from harness.config import load_run_config
    from harness.run.tune import heldout_config

    paper = load_run_config(plan.BASE_PROFILE)
    for algo, trial in verdict.selected_trials(TABLES).items():
        config = heldout_config(algo, profile=plan.BASE_PROFILE, prefix=plan.NAME)
        heldout = heldout_config(algo)
        assert config.profile == verdict.run_name(plan.NAME, algo, trial)
        assert config.train.seed_range == list(plan.SEEDS) and config.train.eval_seed == paper.train.eval_seed
        assert config.train.episodes == paper.train.episodes and config.learner.actor_lr == heldout.learner.actor_lr
        steps = paper.train.episodes * paper.env.max_episode_steps  # the noise decays over the same share of the budget
        share = heldout.learner.noise_decay_steps / (heldout.train.episodes * heldout.env.max_episode_steps)
        assert config.learner.noise_decay_steps == round(share * steps)


def test_paper_tuned_refuses_seeds_outside_the_preregistered_ten():
    result = subprocess.run(
        [sys.executable, "-m", "harness", "paper-tuned", "--algos", "ddpg_single", "--seeds", "10-11"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and result.stderr.splitlines()[-1] == "error: --seeds must be of 0-9, not 10, 11"


def test_the_primary_questions_are_read_by_the_preregistered_rule():
    from harness_helpers import made_up_results

    from harness.analysis.comparisons import NO_DIFFERENCE
    from harness.analysis.tuned_reading import primary_comparisons, primary_table

    assert [c.id for c in primary_comparisons()] == [q.id for q in plan.QUESTIONS]
    cd = [0.9, 1.0, 0.95, 0.85, 1.0, 0.9, 0.95, 1.0, 0.9, 0.85]  # success and distance take the same values here
    single = [0.5, 0.6, 0.4, 0.55, 0.45, 0.6, 0.5, 0.4, 0.5, 0.55]
    maddpg = [0.85, 1.0, 0.95, 0.9, 1.0, 0.85, 0.95, 1.0, 0.9, 0.9]
    table = primary_table(made_up_results({"cd_maddpg": cd, "ddpg_single": single, "maddpg": maddpg})).set_index("id")
    p1, p2, p3 = (table.loc[q] for q in ("P1", "P2", "P3"))
    assert p1["estimate"] == pytest.approx(np.mean(cd) - np.mean(single)) and p1["direction"] == "better"
    assert p1["magnitude"] == "reproduced"  # the pre-registered one-sided rule: the whole interval above +19 points
    assert p1["verdict"] == words.LARGER  # beside it, the two-sided words: beyond the paper's value
    assert p2["estimate"] == pytest.approx((np.mean(single) - np.mean(cd)) / np.mean(single))  # cd farther: worse
    assert p2["direction"] == "worse" and p2["magnitude"] == "not reproduced" and np.isnan(p2["welch_low"])
    assert p2["verdict"] == words.OPPOSITE and list(table.columns)[-1] == "verdict"
    assert p3["direction"] == NO_DIFFERENCE and p3["magnitude"] == "" and np.isfinite(p3["welch_low"])
    raw = [p1["p_permutation"], p2["p_permutation"], p3["p_permutation"]]
    assert list(table["p_holm"]) == pytest.approx(holm(raw)) and p1["p_holm"] >= p1["p_permutation"]


def test_the_reading_joins_the_four_runs_and_the_floor_and_waits_for_every_seed(tmp_path):
    from harness_helpers import fake_trial

    from harness.analysis.tuned_reading import arms, complete

    selected = {"cd_maddpg": 15, "ddpg_single": 13}
    joined = arms(selected)
    assert {a: (arm.run, arm.algo) for a, arm in joined.items()} == {
        "cd_maddpg": ("paper_tuned-cd_maddpg-015", "cd_maddpg"),
        "ddpg_single": ("paper_tuned-ddpg_single-013", "ddpg_single"),
        "random": ("paper", "random"),
    }
    for arm in joined.values():
        for seed in plan.SEEDS[:-1]:
            fake_trial(tmp_path / arm.run / arm.algo / f"seed_{seed}", {"algo": arm.algo, "seed": seed, "profile": arm.run})
    assert not complete(tmp_path, selected)
    for arm in joined.values():
        seed = plan.SEEDS[-1]
        fake_trial(tmp_path / arm.run / arm.algo / f"seed_{seed}", {"algo": arm.algo, "seed": seed, "profile": arm.run})
    assert complete(tmp_path, selected)


def _reading_store(root, tables):
    """A made-up `paper` run (all four learners and random) and the four `paper_tuned` runs, 10 seeds of 400 episodes,
    with `paper`'s tables written and a selection: by default DDPG-Single beats CD-MADDPG, tuned the reverse."""
    import dataclasses

    import pandas as pd
    from harness_helpers import fake_trial

    from harness.analysis import paper
    from harness.analysis.results import Results
    from harness.analysis.tables import write_result_tables
    from harness.analysis.tuned_reading import arms

    selected = {"cd_maddpg": 15, "ddpg": 14, "ddpg_single": 13, "maddpg": 9}
    pd.DataFrame({"algo": list(selected), "trial": list(selected.values())}).to_csv(tables / "tuning_selected.csv", index=False)
    default_rate = {"cd_maddpg": 0.3, "ddpg": 0.0, "ddpg_single": 0.9, "maddpg": 0.4, "random": 0.0}
    tuned_rate = {"cd_maddpg": 0.95, "ddpg": 0.1, "ddpg_single": 0.5, "maddpg": 0.9, "random": 0.0}
    runs = [("paper", algo, default_rate[algo]) for algo in default_rate]
    runs += [(arm.run, arm.algo, tuned_rate[name]) for name, arm in arms(selected).items() if arm.run != "paper"]
    for run, algo, rate in runs:
        for seed in plan.SEEDS:
            noise = 0.01 * ((seed * 7) % 5)
            distance = 0.2 - (0.15 * rate) * np.minimum(np.arange(400) / 100, 1.0) + noise
            episodes = pd.DataFrame(
                {
                    "episode": np.arange(1, 401),
                    "success": (np.arange(400) % 10 < 10 * rate).astype(float),
                    "return": -1.0,
                    "min_horizontal_distance_m": distance,
                    "final_horizontal_distance_m": distance,
                    "final_angle_deg": 5.0,
                    "final_height_m": 0.01,
                }
            )
            evals = pd.DataFrame(
                {
                    "episode": [0, 400],
                    "success_rate": [0.0, min(1.0, rate + noise)],
                    "return": 0.0,
                    "min_horizontal_distance_m": 0.02,
                    "final_horizontal_distance_m": 0.03,
                    "final_angle_deg": 4.0,
                    "final_height_m": 0.01,
                }
            )
            meta = {"algo": algo, "seed": seed, "profile": run, "config": {"env": dataclasses.asdict(paper.TASK)}}
            meta |= {
                "wall_time_s": 10.0,
                "env_time_s": 1.0,
                "update_time_s": 8.0,
                "env_steps": 4000,
                "cpu": "unit CPU",
                "torch_threads": 1,
            }
            fake_trial(root / run / algo / f"seed_{seed}", meta, episodes, evals)
    write_result_tables(Results.open(root, "paper"), tables)
    return selected


def test_the_reading_writes_nothing_until_every_seed_is_in_then_its_tables_and_figures(tmp_path):
    import pandas as pd

    from harness.analysis.tuned_reading import reading_section, trials_in, write_reading

    root, tables, figures = tmp_path / "runs", tmp_path / "tables", tmp_path / "figures"
    tables.mkdir(parents=True)
    selected = _reading_store(root, tables)
    assert trials_in(root, selected) == 40
    last = root / "paper_tuned-maddpg-009" / "maddpg" / "seed_9"
    (last / "manifest.json").rename(last / "manifest.json.away")  # one trial still training
    assert trials_in(root, selected) == 39 and write_reading(root, tables, figures) == []
    assert not list(tables.glob("paper_tuned_*")) and not figures.exists()
    assert reading_section(tables, root).startswith("Pending: 39 of 40 trials are in.")
    (last / "manifest.json.away").rename(last / "manifest.json")
    names = {p.name for p in write_reading(root, tables, figures)}
    assert {"paper_tuned_primary.md", "paper_tuned_flips.csv", "paper_tuned_claims.csv", "paper_tuned_final.csv"} <= names
    assert {"paper_tuned_fig5_success_rate.png", "paper_tuned_default_tuned.png"} <= names
    primary = pd.read_csv(tables / "paper_tuned_primary.csv").set_index("id")
    assert primary.loc["P1", "direction"] == "better" and primary.loc["P1", "n"] == 10
    assert primary.loc["P1", "estimate"] == pytest.approx(0.45, abs=0.02)  # 95% against 50%, evaluation noise aside
    flips = pd.read_csv(tables / "paper_tuned_flips.csv").set_index("claim")
    points = "success rate: CD-MADDPG over DDPG-Single (absolute points)"
    assert flips.loc[points, "verdict_default"] == words.OPPOSITE and flips.loc[points, "verdict_tuned"] == words.LARGER
    assert flips.loc[points, "flipped"]
    assert flips.loc["DDPG-Single: final evaluation success", "ours_default"].endswith("(n=10)")
    assert "**flipped**" in (tables / "paper_tuned_flips.md").read_text()
    exploratory = pd.read_csv(tables / "paper_tuned_exploratory.csv").set_index("id")  # P1, P2 against the default
    assert list(exploratory.index) == ["E1", "E2"] and set(exploratory["against"]) == {"ddpg_single_default"}
    assert exploratory.loc["E1", "estimate"] == pytest.approx(0.05, abs=0.02)  # 95% against the default's 90%
    section = reading_section(tables, root)
    assert "| P1 | CD-MADDPG - DDPG-Single |" in section and "| E1 | CD-MADDPG - DDPG-Single (default) |" in section
    assert section.index("| P3 |") < section.index("**Not pre-registered**") < section.index("| E2 |")
    before = {p.name: p.read_bytes() for p in tables.glob("paper_tuned_*")}
    write_reading(root, tables, figures)
    assert {p.name: p.read_bytes() for p in tables.glob("paper_tuned_*")} == before  # regenerates byte for byte


def test_the_readmes_answer_is_pending_until_the_reading_exists_then_leads_with_the_levels_and_the_fair_margin(tmp_path):
    import shutil

    from harness.analysis.answer import MAX_DETAIL_WORDS, MAX_WORDS, answer_sentences, word_count
    from harness.analysis.tuned_reading import write_reading

    root, tables = tmp_path / "runs", tmp_path / "tables"
    tables.mkdir()
    _reading_store(root, tables)
    shutil.copy(TABLES / "tuning_heldout.csv", tables)
    last = root / "paper_tuned-ddpg-014" / "ddpg" / "seed_9"
    (last / "manifest.json").rename(last / "manifest.json.away")
    plain, first, second, third = answer_sentences(tables, root)
    assert plain.startswith("The answer at the paper's budget is pending: 39 of 40 `paper_tuned` trials are in")
    assert first.startswith("**The pre-registered reading at the paper's budget**: pending, 39 of 40 trials in")
    assert second.startswith("**Default settings** (untuned, 400 episodes, 10 seeds)") and "MADDPG" in third
    (last / "manifest.json.away").rename(last / "manifest.json")
    write_reading(root, tables, tmp_path / "figures")
    plain, first, *_ = answer_sentences(tables, root)
    assert word_count(plain) <= MAX_WORDS and word_count(first) <= MAX_DETAIL_WORDS
    assert plain.startswith("Tuned at the paper's budget (400 episodes, 10 seeds), CD-MADDPG reaches 97% success")
    assert "Its margin over DDPG-Single's better configuration (default) is +5 points [" in plain
    assert "(paper +19): direction as the paper's, smaller" in plain  # E1, on the wider of bootstrap and Welch
    assert "no other learner's interval reaches 96%" in plain
    assert "the curiosity ablations are pending" in plain  # no ablation tables in this store
    assert "CD-MADDPG minus DDPG-Single +45 points [" in first and f"{words.LARGER}, against a tuned DDPG-Single" in first
    assert "Holm p = " in first and "reproduced" not in first  # the one-sided rule's word stays in its own column


def test_the_committed_reading_regenerates_byte_for_byte_from_the_store(tmp_path):
    """The committed `paper_tuned` tables (P1-P3, E1-E2, the flips table and the tables of a profile) are what
    today's code reads from the committed trials and `paper`'s committed tables (figures: the next test, slow)."""
    import filecmp
    import shutil

    from harness.analysis.tuned_reading import write_reading

    tables = tmp_path / "tables"
    shutil.copytree(TABLES, tables)
    for path in tables.glob("paper_tuned_*"):
        path.unlink()
    written = write_reading(ROOT / "results" / "runs", tables, None)
    committed = {
        p.name for p in TABLES.glob("paper_tuned_*") if not p.name.startswith(("paper_tuned_tolerance", "paper_tuned_robustness"))
    }
    assert {p.name for p in written} == committed | {"paper_tuned.tables.json"}  # with the set's stamp
    assert [p.name for p in written if not filecmp.cmp(p, TABLES / p.name, shallow=False)] == []


@pytest.mark.slow
def test_the_committed_reading_figures_regenerate_byte_for_byte(tmp_path):
    """The committed `paper_tuned` figures are what today's code draws from the committed trials, on a CPU kind where
    figure bytes were checked (minutes: 20,000 episodes of bootstrap bands)."""
    import filecmp
    import shutil

    from harness_helpers import skip_unless_figure_bytes_checked_here

    from harness.analysis.tuned_reading import write_reading

    skip_unless_figure_bytes_checked_here()
    tables, figures = tmp_path / "tables", tmp_path / "figures"
    shutil.copytree(TABLES, tables)
    drawn = [p for p in write_reading(ROOT / "results" / "runs", tables, figures) if p.parent == figures]
    assert {p.name for p in drawn} == {p.name for p in (ROOT / "figures").glob(f"{plan.NAME}_*")}
    assert [p.name for p in drawn if not filecmp.cmp(p, ROOT / "figures" / p.name, shallow=False)] == []
