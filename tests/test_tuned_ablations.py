"""The pre-registration of the ablations at the tuning budget (harness/tuned_ablations.py): its generated text is its
data, its arms change one thing of a parent's selected configuration, and their names never match a held-out run."""

import math
import re
from pathlib import Path

import pandas as pd
import pytest

from harness import protocol
from harness import tuned_ablations as plan
from harness.analysis import ablations

ROOT = Path(__file__).resolve().parents[1]


def test_the_preregistration_section_in_paper_repro_is_generated_from_its_data():
    from harness.analysis.report import replace_section

    text = (ROOT / "paper_repro.md").read_text()
    assert replace_section(text, "tuned_ablations_preregistration", ablations.preregistration_section()) == text
    assert plan.HOLDS in text and all(f"`{arm.name}`" in text for arm in plan.ARMS)


def test_the_seeds_extend_the_committed_test_seeds_and_arm_names_never_match_a_heldout_run():
    assert plan.SEEDS[: len(protocol.TEST_SEEDS)] == protocol.TEST_SEEDS and len(set(plan.SEEDS)) == 10
    heldout = re.compile(rf"{protocol.TEST_PROFILE}-\w+-\d{{3}}")
    assert not any(heldout.fullmatch(f"{plan.ARM_PREFIX}-{arm.name}") for arm in plan.ARMS)
    sides = {side for c in plan.PRIMARY + plan.SECONDARY + plan.CONFIRMATION for side in (c.better, c.baseline)}
    assert {s.removeprefix("arm:") for s in sides if s.startswith("arm:")} <= {arm.name for arm in plan.ARMS}


def test_each_arm_is_its_parents_selected_configuration_with_one_thing_changed():
    from harness.run.tune import arm_config, heldout_config

    for arm in plan.ARMS:
        config, parent = arm_config(arm), heldout_config(arm.parent)
        assert config.profile == f"ablation-{arm.name}" and config.train == parent.train and config.env == parent.env
        changed = {k for k, v in vars(config.learner).items() if getattr(parent.learner, k) != v}
        if arm.per_from is None:
            assert changed == set()  # only the registry entry (the replay) differs
        else:
            donor = heldout_config(arm.per_from).learner
            assert changed <= {"per_alpha", "per_beta_start", "per_beta_steps", "forward_normalization"}
            assert all(getattr(config.learner, k) == getattr(donor, k) for k in changed)


def test_the_contrasts_are_read_in_their_holm_families_and_the_confirmation_on_the_new_seeds_alone():
    from harness_helpers import made_up_results

    from harness.analysis.readings.ablations import arms, confirmation_on_new_seeds, contrast_table, contrasts
    from harness.analysis.stats import holm

    assert [c.id for c in contrasts()] == ["A1", "A2", "A3", "A4", "S1", "S2", "S3", "C1", "C2"]
    assert arms({"maddpg": 9})["maddpg"].run == "tune_test-maddpg-009"
    assert (arms({})["arm:cd_uniform"].run, arms({})["arm:cd_uniform"].algo) == ("ablation-cd_uniform", "maddpg")
    cd = [0.9, 0.95, 0.85, 0.9, 0.8, 0.95, 0.9, 0.85, 0.9, 0.95]
    values = {"cd_maddpg": cd, "arm:cd_uniform": [v - 0.3 for v in cd], "maddpg": [1.0] * 9 + [0.95]}
    values["ddpg_single"] = [0.4, 0.5, 0.3, 0.45, 0.5, 0.35, 0.4, 0.5, 0.45, 0.4]
    results = made_up_results(values, first_seed=2000)
    table = contrast_table(results).set_index("id")
    assert list(table.index) == ["A1", "S1", "S3", "C1", "C2"]  # the arms not run leave their contrasts out
    assert table.loc["A1", "p_holm"] == table.loc["A1", "p_permutation"] and table.loc["A1", "direction"] == "better"
    assert table.loc["S1", "p_holm"] == table.loc["S1", "p_permutation"] and pd.isna(table.loc["S1", "family"])
    assert list(table.loc[["C1", "C2"], "p_holm"]) == holm(list(table.loc[["C1", "C2"], "p_permutation"]))
    assert table.loc["C1", "direction"] == "worse"
    alone = confirmation_on_new_seeds(results).set_index("id")
    assert list(alone.index) == ["C1", "C2"] and set(alone["n"]) == {5}


def test_the_reading_waits_for_every_arms_ten_seeds_then_writes_its_tables_and_section(tmp_path):
    from harness_helpers import fake_trial

    from harness.analysis.answer import ablations_text, curiosity_bound, curiosity_clause
    from harness.analysis.readings.ablations import arms, reading_section, trials_in, write_reading

    tables, root = tmp_path / "tables", tmp_path / "runs"
    tables.mkdir()
    selected = {"cd_maddpg": 15, "ddpg": 14, "ddpg_single": 13, "maddpg": 9}
    pd.DataFrame({"algo": list(selected), "trial": list(selected.values())}).to_csv(tables / "tuning_selected.csv", index=False)
    rates = {"cd_maddpg": 0.9, "maddpg": 1.0, "ddpg_single": 0.4, "arm:cd_uniform": 0.95, "arm:cd_td_per": 0.9}
    rates |= {"arm:maddpg_curious": 0.95, "arm:single_curious": 0.4}
    every = arms(selected)
    for name, rate in rates.items():
        arm = every[name]
        for seed in plan.SEEDS:
            evals = pd.DataFrame({"episode": [0, 1], "success_rate": [0.0, min(1.0, rate + 0.01 * (seed % 3))]})
            evals = evals.assign(**{m: 0.0 for m in ("return", "final_horizontal_distance_m")})
            evals = evals.assign(min_horizontal_distance_m=[0.1, 0.05 * (1 - rate)])  # the better arm closer
            evals = evals.assign(final_angle_deg=0.0, final_height_m=0.0)
            episodes = evals.drop(columns="success_rate").iloc[1:].assign(success=0.0)
            meta = {"algo": arm.algo, "seed": seed, "profile": arm.run}
            fake_trial(root / arm.run / arm.algo / f"seed_{seed}", meta, episodes, evals)
    assert trials_in(root, selected) == (70, 70)
    last = root / every["arm:cd_td_per"].run / "maddpg_td_per" / "seed_2009"
    (last / "manifest.json").rename(last / "away")
    assert write_reading(root, tables) == [] and reading_section(tables, root).startswith("Pending: 69 of the 70 trials")
    assert curiosity_clause(tables, root) == "the curiosity ablations are pending (69 of 70 trials in)"
    (last / "away").rename(last / "manifest.json")
    assert [p.name for p in write_reading(root, tables)] == [
        "tuned_ablations.csv", "tuned_ablations.md", "tuned_ablations_confirmation.csv", "tuned_ablations_confirmation.md"
    ]  # fmt: skip
    pooled = pd.read_csv(tables / "tuned_ablations.csv").set_index("id")
    assert set(pooled.index) == {"A1", "A2", "A3", "A4", "S1", "S2", "S3", "C1", "C2"} and set(pooled["n"]) == {10}
    assert pooled.loc["S1", "direction"] == "better" and pooled.loc["C1", "estimate"] == pytest.approx(-0.1, abs=0.02)
    assert pooled.loc["S1", "distance_estimate"] == pytest.approx(0.03)  # beside, positive = closer: 0.05 * (1 - 0.4)
    assert pooled.loc["A1", "distance_estimate"] == pytest.approx(-0.0025)  # cd_maddpg (0.9) farther than cd_uniform
    confirmation = pd.read_csv(tables / "tuned_ablations_confirmation.csv")
    assert list(confirmation["id"]) == ["C1", "C2"] and set(confirmation["n"]) == {5}
    section = reading_section(tables, root)
    assert "| detectable | distance (cm closer) [bootstrap] |" in section and "| +3.0 [+3.0, +3.0] |" in section
    assert "| A1 | curiosity against uniform replay" in section
    text = ablations_text(pooled)  # README's fourth detail: A1-A4 on their named intervals, curiosity's side first
    assert text.startswith("A1 against uniform replay ") and "A4 added to DDPG-Single +0 [" in text
    assert curiosity_bound(pooled) == math.ceil(100 * max(pooled.loc[["A1", "A2", "A3"], "welch_high"]))
    assert curiosity_clause(tables, root).endswith(f"(MADDPG-family gains above {curiosity_bound(pooled)} points excluded)")
    assert "; on the 5 seeds added after the first five" not in text and "| S3 * |" in section and "confirmation" in section


def test_the_committed_reading_regenerates_byte_for_byte_from_the_store(tmp_path):
    """The committed tables of this reading are what today's code reads from the committed trials and the tuning
    study's committed selection; while any trial it needs is missing, none is committed and none is written."""
    import filecmp
    import shutil

    from harness.analysis.readings.ablations import write_reading
    from harness.store import TABLES_DIR

    names = [f"{table}.{ext}" for table in ("tuned_ablations", "tuned_ablations_confirmation") for ext in ("csv", "md")]
    tables = tmp_path / "tables"
    shutil.copytree(TABLES_DIR, tables)
    for name in names:
        (tables / name).unlink(missing_ok=True)
    written = write_reading(ROOT / "results" / "runs", tables)
    assert sorted(p.name for p in written) == sorted(n for n in names if (TABLES_DIR / n).exists())
    assert [p.name for p in written if not filecmp.cmp(p, TABLES_DIR / p.name, shallow=False)] == []


def test_every_committed_heldout_run_and_arm_has_its_ten_seeds_trained_with_its_rules_configuration():
    """Each stored held-out run (today's, each selected one, the SB3 peers beside the selected DDPG-Single) and each
    ablation arm holds exactly the pre-registered seeds, every trial verified against its manifest and trained with
    the configuration its rule gives now: an edit to ``configs/tune_test.toml`` or to a study, an arm trained from
    another configuration, or a seed missing or extra, fails here."""
    from harness.cast import PEERS
    from harness.config import load_run_config
    from harness.run.tune import arm_config, heldout_config
    from harness.store import completed_trials, stale_trials

    runs = [(load_run_config(plan.PROFILE), protocol.ALGORITHMS)]
    runs += [(heldout_config(algo), (algo, *PEERS) if algo == "ddpg_single" else (algo,)) for algo in protocol.ALGORITHMS]
    runs += [(arm_config(arm), (arm.algo,)) for arm in plan.ARMS]
    for config, entrants in runs:
        trials = completed_trials(ROOT / "results" / "runs", config.profile)
        assert sorted((algo, seed) for algo, seed, _ in trials) == sorted(
            (algo, seed) for algo in entrants for seed in plan.SEEDS
        ), config.profile
        assert stale_trials(trials, config.to_dict()) == [], config.profile
