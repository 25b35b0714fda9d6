"""The pre-registration of the ablations at the tuning budget (harness/tuned_ablations.py): its generated text is its
data, its arms change one thing of a parent's selected configuration, and their names never match a held-out run."""

import re
from pathlib import Path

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
