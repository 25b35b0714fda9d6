"""The `paper_tuned` pre-registration (harness/paper_tuned.py): its generated text is its data, the tuning study's
protocol it builds on is as committed, its power statement and cost estimate read only what was committed before
it, and its runs are the selected configurations at the paper's budget."""

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

from harness import paper_tuned as plan
from harness.analysis import verdict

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
