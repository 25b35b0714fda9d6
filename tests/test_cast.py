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
