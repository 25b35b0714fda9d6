"""harness.cast: a stored label is display text or refused, and an outside learner is never relabelled."""

import pytest

from harness.store import StoreError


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


def test_an_outside_learner_cannot_take_another_entrants_label():
    """Round-3 attack 8: an outside learner labelled "CD-MADDPG" gave two legend lines of that name."""
    from harness.cast import check_label, show_as

    with pytest.raises(ValueError, match="label 'CD-MADDPG' is cd_maddpg's"):
        check_label("my_learner", "CD-MADDPG")
    with pytest.raises(ValueError, match="is cd_maddpg's"):
        check_label("my_learner", "cd-maddpg")  # not by case either
    show_as("first_outside", "Mine")
    with pytest.raises(ValueError, match="label 'Mine' is first_outside's"):
        show_as("second_outside", "Mine")


def test_training_an_outside_learner_with_a_cast_label_is_refused(tmp_path):
    import sys

    sys.path.insert(0, str(tmp_path))
    (tmp_path / "impostor.py").write_text(
        "from linear_model_learner import linear_model\n"
        "def make(env, config, seed):\n"
        "    agent = linear_model(env, config, seed)\n"
        "    agent.label = 'CD-MADDPG'\n"
        "    return agent\n"
    )
    from harness_helpers import tiny_config

    from envs import UR5SuctionEnv
    from harness.run.agents import build_agent

    config = tiny_config()
    env = UR5SuctionEnv(config.env)
    try:
        with pytest.raises(ValueError, match="is cd_maddpg's"):
            build_agent("impostor:make", env, config, 0)
    finally:
        env.close()
        sys.path.remove(str(tmp_path))
