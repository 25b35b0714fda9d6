"""harness.study: the study's files are read as data (an edited score selects nothing), one process at a time."""

import json
import shutil

import pytest

from harness.store import StoreError


def test_an_edited_journal_score_selects_nothing(tmp_path):
    from harness.study import TUNING_ROOT, trials_table

    shutil.copytree(TUNING_ROOT, tmp_path / "tuning")
    journal = tmp_path / "tuning" / "ddpg_single" / "journal.log"
    lines = journal.read_text().splitlines()
    for i, line in enumerate(lines):
        entry = json.loads(line)
        if entry["op_code"] == 6 and entry.get("values"):  # a trial's final value
            entry["values"] = [entry["values"][0] + 1.0]
            lines[i] = json.dumps(entry)
            break
    journal.write_text("\n".join(lines) + "\n")
    with pytest.raises(StoreError, match="scores differ from those of its evaluations CSV"):
        trials_table(tmp_path / "tuning")


def test_a_second_tune_process_on_one_study_is_refused_naming_the_holder(tmp_path):
    from harness.store import exclusive

    with exclusive(tmp_path / "ddpg" / ".lock", "the ddpg study"):
        with pytest.raises(StoreError, match=r"the ddpg study is in use by process \d+"):
            with exclusive(tmp_path / "ddpg" / ".lock", "the ddpg study"):
                pass
    with exclusive(tmp_path / "ddpg" / ".lock", "the ddpg study"):  # released: free again
        pass


def test_a_complete_journal_trial_without_evaluations_is_one_line_not_a_traceback(tmp_path):
    """Round-3 attack 16 (its last case): a journal whose trial is COMPLETE with a value but no evaluations raised
    ``max() arg is an empty sequence``. Now it is refused as a score that its evaluations do not give."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    from harness.study import trials_table

    (tmp_path / "ddpg").mkdir()
    storage = JournalStorage(JournalFileBackend(str(tmp_path / "ddpg" / "journal.log")))
    study = optuna.create_study(study_name="tune-ddpg", storage=storage, direction="maximize")
    trial = study.ask({"actor_lr": optuna.distributions.FloatDistribution(1e-4, 3e-3, log=True)})
    study.tell(trial, 0.5)
    with pytest.raises(StoreError, match="scores differ from those of its evaluations CSV"):
        trials_table(tmp_path)
