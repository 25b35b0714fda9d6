"""The tuning study: its protocol matches its profiles, today's configuration is trial 0, a crash never pays, the
study resumes after a kill to the uninterrupted result, pruning stops a trial, and committed studies follow the
pre-registration."""

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
import pytest

from harness import protocol
from harness.__main__ import main
from harness.analysis.readings import heldout
from harness.config import load_run_config
from harness.run import tune
from harness.run.checkpoint import load_checkpoint_file, save_checkpoint_file
from harness.study import TUNING_ROOT, intermediate_scores, late_means, load_evaluations

TINY = """
extends = "tune"
[train]
episodes = 6
eval_every = 2
eval_episodes = 3
checkpoint_every = 3
[env]
max_episode_steps = 20
[learner]
warmup_steps = 40
batch_size = 16
noise_decay_steps = 30
per_beta_steps = 60
"""


@pytest.fixture
def tiny(tmp_path) -> str:
    """A tuning profile small enough to run a few trials in seconds (the `tune` profile, shrunk)."""
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return str(path)


def _study(algo: str, trials: int, root: Path, profile: str, tick=lambda: None) -> list[tuple]:
    study = tune.run_study(algo, trials, root / "study", root / "runs", say=lambda _: None, tick=tick, profile=profile)
    return [(t.number, t.state, t.params, t.value, t.intermediate_values) for t in study.trials]


def test_the_protocol_states_the_tuning_profiles_budget_seeds_and_targets():
    tune_config, test_config = load_run_config(protocol.PROFILE), load_run_config(protocol.TEST_PROFILE)
    train = tune_config.train
    assert (train.episodes, tuple(train.seed_range), train.eval_every, train.eval_episodes) == (
        protocol.EPISODES,
        protocol.SEEDS,
        protocol.EVAL_EVERY,
        protocol.EVAL_TARGETS,
    )
    assert tuple(test_config.train.seed_range) == protocol.TEST_SEEDS
    assert test_config.train.eval_episodes == protocol.TEST_TARGETS and test_config.train.episodes == protocol.EPISODES
    assert protocol.TRIALS >= 20 and set(protocol.ALGORITHMS) == {"ddpg", "ddpg_single", "maddpg", "cd_maddpg"}


@pytest.mark.parametrize("algo", protocol.ALGORITHMS)
def test_todays_configuration_lies_in_the_space_and_trial_zero_trains_exactly_it(algo):
    today = load_run_config(protocol.PROFILE)
    params = tune.todays_params(algo, today)
    assert {k.name for k in protocol.space(algo)} == set(params)
    assert all(knob.contains(params[knob.name]) for knob in protocol.space(algo))
    trial_zero = tune.trial_config(algo, 0, params)
    assert trial_zero.profile == f"tune-{algo}-000" and trial_zero.learner == today.learner
    assert trial_zero.env.collision_reward == today.env.collision_reward  # -110, now stated as a value of its own
    assert dataclasses.replace(trial_zero.env, collision_reward_value=0.0) == today.env
    assert trial_zero.train == today.train


def test_the_space_differs_between_learners_only_by_the_knobs_they_have():
    names = {algo: {k.name for k in protocol.space(algo)} for algo in protocol.ALGORITHMS}
    assert names["ddpg"] == names["ddpg_single"]
    assert names["maddpg"] - names["ddpg"] == {"actor_others"}
    assert names["cd_maddpg"] - names["maddpg"] == {"per_alpha", "per_beta_start", "per_beta_fraction", "forward_normalization"}
    with pytest.raises(ValueError, match="tuning study covers"):
        protocol.space("maddpg_td_per")


@pytest.mark.parametrize("gamma", next(k for k in protocol.SPACE if k.name == "gamma").choices)
@pytest.mark.parametrize("scale", [1.0, 1.0001, 3.7, 6.0])
def test_no_collision_scale_lets_a_crash_pay_and_fractions_follow_the_budget(gamma, scale):
    params = {"gamma": gamma, "collision_scale": scale, "noise_decay_fraction": 0.1, "per_beta_fraction": 1.0}
    config = tune.trial_config("cd_maddpg", 7, params)  # load_run_config refuses a collision reward that pays
    env = config.env
    worst = protocol.worst_carry_on_return(env.max_step_penalty, gamma, env.max_episode_steps)
    assert env.collision_reward <= worst and env.collision_reward == pytest.approx(scale * worst, abs=0.01)
    assert config.learner.noise_decay_steps == 30_000 and config.learner.per_beta_steps == 300_000


def test_a_study_killed_mid_trial_resumes_to_the_uninterrupted_study(tiny, tmp_path):
    whole = _study("ddpg_single", 3, tmp_path / "whole", tiny)
    ticks = 0

    def kill_in_trial_one() -> None:  # trial 0 is 3 x 6 episodes; die halfway through trial 1
        nonlocal ticks
        ticks += 1
        if ticks == 18 + 10:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _study("ddpg_single", 3, tmp_path / "killed", tiny, tick=kill_in_trial_one)
    journal = tune.journal_path(tmp_path / "killed" / "study", "ddpg_single")
    size = journal.stat().st_size
    killed = tune.open_study("ddpg_single", tmp_path / "killed" / "study")
    assert journal.stat().st_size == size  # opening an existing study writes nothing
    assert [t.state for t in killed.trials] == [optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.RUNNING]
    checkpoints = list((tmp_path / "killed" / "runs").rglob("checkpoint.pt"))
    assert checkpoints  # trial 1 resumes from its seeds' checkpoints
    for path in checkpoints:  # as if trial 1 had trained for an hour before the kill: its cost must count that hour
        save_checkpoint_file(path, {**load_checkpoint_file(path), "wall_time_s": 3600.0})
    assert _study("ddpg_single", 3, tmp_path / "killed", tiny) == whole
    resumed = tune.open_study("ddpg_single", tmp_path / "killed" / "study").trials
    assert 3600 < resumed[1].user_attrs["core_seconds"] < 3600 + resumed[2].user_attrs["core_seconds"] + 60
    for name in ("trial_000.csv", "trial_001.csv", "trial_002.csv"):
        a = pd.read_csv(tmp_path / "whole" / "study" / "ddpg_single" / name)
        b = pd.read_csv(tmp_path / "killed" / "study" / "ddpg_single" / name)
        pd.testing.assert_frame_equal(a, b)
    # each journal score is the score of the committed evaluations, recomputed by the analysis side
    evals = load_evaluations(tmp_path / "whole" / "study", "ddpg_single")
    for number, state, params, value, intermediate in whole:
        scores = intermediate_scores(evals[evals.trial == number])
        assert dict(zip(scores.index.astype(int), scores)) == pytest.approx(intermediate) and value == scores.iloc[-1]
    assert whole[0][2] == tune.todays_params("ddpg_single", load_run_config(tiny))


def test_a_pruned_trial_stops_at_its_evaluation_keeps_its_rows_and_frees_its_checkpoints(tiny, tmp_path, monkeypatch):
    def should_prune(trial: optuna.Trial) -> bool:
        return trial.number == 1 and max(trial.study._storage.get_trial(trial._trial_id).intermediate_values) >= 2

    monkeypatch.setattr(optuna.Trial, "should_prune", should_prune)
    trials = _study("maddpg", 2, tmp_path, tiny)
    assert [t[1] for t in trials] == [optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED]
    assert sorted(trials[1][4]) == [0, 2] and trials[1][3] == trials[1][4][2]
    rows = pd.read_csv(tmp_path / "study" / "maddpg" / "trial_001.csv")
    assert sorted(rows.episode.unique()) == [0, 2] and sorted(rows.seed.unique()) == list(protocol.SEEDS)
    assert not list((tmp_path / "runs" / "tiny-maddpg-001").rglob("checkpoint.pt"))


def test_a_trial_that_diverges_fails_counts_and_the_study_goes_on(tiny, tmp_path, monkeypatch):
    from algorithms import learner
    from algorithms.learner import DivergenceError

    steps = 0
    real = learner.step_together

    def diverge_in_trial_zero(learners):
        nonlocal steps
        steps += 1
        if steps == 3:
            raise DivergenceError("update 3: critic_loss = nan")
        return real(learners)

    monkeypatch.setattr(learner, "step_together", diverge_in_trial_zero)
    trials = _study("ddpg", 2, tmp_path, tiny)
    assert [t[1] for t in trials] == [optuna.trial.TrialState.FAIL, optuna.trial.TrialState.COMPLETE]
    failed = tune.open_study("ddpg", tmp_path / "study").trials[0]
    assert failed.user_attrs["failure"].startswith("diverged: update 3") and failed.value is None
    assert (tmp_path / "study" / "ddpg" / "trial_000.csv").exists()
    assert not list((tmp_path / "runs" / "tiny-ddpg-000").rglob("checkpoint.pt"))


def test_the_search_as_data_selects_by_the_preregistered_rule(tiny, tmp_path):
    from harness.analysis import tuning as analysis

    trials = _study("ddpg_single", 3, tmp_path, tiny)
    tables = tmp_path / "tables"
    tables.mkdir()
    analysis.write_tuning(tmp_path / "study", tables, tmp_path / "figures", tmp_path / "runs")  # no held-out runs
    table = pd.read_csv(tables / "tuning_trials.csv")
    assert list(table.trial) == [0, 1, 2] and list(table.score) == pytest.approx([t[3] for t in trials], rel=1e-5)  # 6 digits
    best = max(range(3), key=lambda i: (trials[i][3], -i))
    chosen = pd.read_csv(tables / "tuning_selected.csv").set_index("knob")
    assert set(chosen.trial) == {best} and float(chosen.loc["actor_lr", "selected"]) == pytest.approx(trials[best][2]["actor_lr"])
    assert float(chosen.loc["actor_lr", "today"]) == load_run_config(tiny).learner.actor_lr
    section = analysis.results_section(tables)
    assert "| DDPG-Single | 3 of 20 (3 / 0 / 0) |" in section and f"cm), trial {best} |" in section
    late = late_means(load_evaluations(tmp_path / "study", "ddpg_single"))
    assert list(table.late_success) == pytest.approx(list(late["success_rate"]), rel=1e-5)
    assert (tmp_path / "figures" / "tuning_search.png").exists()


def test_the_committed_tuning_tables_are_those_of_the_committed_studies(tmp_path):
    from harness.analysis import tuning as analysis
    from harness.store import TABLES_DIR

    analysis.write_tuning(TUNING_ROOT, tmp_path, tmp_path / "figures")
    for name in ("tuning_trials.csv", "tuning_selected.csv", "tuning_importance.csv", "tuning_heldout.csv", "tuning_gains.csv"):
        assert (tmp_path / name).read_text() == (TABLES_DIR / name).read_text(), f"{name}: run python -m harness tuning"


def test_the_heldout_check_waits_for_the_whole_search_then_trains_the_selected_config_beside_todays(tiny, tmp_path, monkeypatch):
    from harness.run.group import run_group

    trials = _study("ddpg_single", 2, tmp_path, tiny)
    with pytest.raises(ValueError, match="has 2 of 20 trials"):
        tune.heldout_config("ddpg_single", tmp_path / "study")
    monkeypatch.setattr(protocol, "TRIALS", 2)
    test_profile = tmp_path / "tune_test.toml"  # the test profile, shrunk as the tiny tuning profile is
    test_profile.write_text(TINY.replace("[train]", "[train]\nfirst_seed = 2000\nseeds = 2\neval_seed = 27182"))
    chosen = tune.heldout_config("ddpg_single", tmp_path / "study", profile=str(test_profile))
    best = max(range(2), key=lambda i: (trials[i][3], -i))
    assert chosen.profile == f"tune_test-ddpg_single-{best:03d}"
    assert chosen.learner.actor_lr == trials[best][2]["actor_lr"] and chosen.train.seed_range == [2000, 2001]
    today = load_run_config(str(test_profile))
    training = tmp_path / "runs" / today.profile / "ddpg_single" / "seed_2000"  # a held-out run still training
    training.mkdir(parents=True)
    (training / "progress.json").write_text("{}")
    assert heldout.heldout_results(tmp_path / "runs", {"ddpg_single": best}) is None  # not yet part of the check (nor an error)
    shutil.rmtree(training)
    for config in (today, chosen):
        folders = [tmp_path / "runs" / config.profile / "ddpg_single" / f"seed_{s}" for s in (2000, 2001)]
        run_group("ddpg_single", [2000, 2001], config, folders)
    selected = {"ddpg_single": best}
    checked = heldout.heldout_results(tmp_path / "runs", selected)
    table = heldout.heldout_table(checked, heldout.heldout_core_hours(tmp_path / "runs", selected))
    gains = heldout.gains_table(checked)
    assert set(table.config) == {"today", "selected"} and set(table.n) == {2} and set(table.entrant) == {"ddpg_single"}
    group = [
        json.loads((tmp_path / "runs" / today.profile / "ddpg_single" / f"seed_{s}" / "meta.json").read_text())
        for s in (2000, 2001)
    ]
    today_hours = table.loc[table.config == "today", "core_hours"]
    assert today_hours.to_numpy() == pytest.approx(max(m["wall_time_s"] for m in group) / 3600)  # the group's time, once
    assert list(gains.baseline) == ["today", "today"] and set(gains.n) == {2}  # no peer trained: no peer row
    tables = tmp_path / "tables"
    tables.mkdir()
    table.to_csv(tables / "tuning_heldout.csv", index=False)
    gains.to_csv(tables / "tuning_gains.csv", index=False)
    section = heldout.heldout_section(tables)
    assert f"| DDPG-Single | selected (`tune_test-ddpg_single-{best:03d}`) | 2 |" in section
    assert "| DDPG-Single | today (`tune_test`) | 2 |" in section and section.count(" | 0.0 |") == 2  # seconds of training
    assert "| DDPG-Single selected | DDPG-Single today | " in section


def test_the_gains_are_selected_against_today_and_the_selected_ddpg_single_against_each_peer():
    from harness_helpers import made_up_results

    from harness.analysis.readings.heldout import arm_name

    values = {  # success and distance take the same values here (made_up_results)
        arm_name("maddpg", "today", "maddpg"): [0.0, 0.2],
        arm_name("maddpg", "selected", "maddpg"): [0.4, 0.6, 0.8],
        arm_name("ddpg_single", "selected", "sb3_td3"): [0.1, 0.3],
        arm_name("ddpg", "today", "ddpg"): [0.5, 0.5],  # no selected run: no gain yet
    }
    gains = heldout.gains_table(made_up_results(values)).set_index(["algo", "baseline", "metric"])
    assert len(gains) == 2  # the peer has no selected DDPG-Single to stand against
    success, distance = gains.loc[("maddpg", "today", "success")], gains.loc[("maddpg", "today", "min_horizontal_distance_m")]
    assert success["estimate"] == pytest.approx(0.5) and distance["estimate"] == pytest.approx(-0.5)  # farther: worse
    assert (success["n"], success["n_baseline"]) == (3, 2)
    assert success["ci_low"] <= 0.5 <= success["ci_high"] and success["detectable"] > 0
    assert success["p_permutation"] == pytest.approx(0.2) and success["welch_low"] < 0.5 < success["welch_high"]
    values[arm_name("ddpg_single", "selected", "ddpg_single")] = [0.5, 0.7]
    peer = heldout.gains_table(made_up_results(values)).set_index(["algo", "baseline", "metric"])
    assert peer.loc[("ddpg_single", "sb3_td3", "success"), "estimate"] == pytest.approx(0.4)
    assert peer.loc[("ddpg_single", "sb3_td3", "success"), "entrant"] == "ddpg_single"
    values[arm_name("cd_maddpg", "selected", "cd_maddpg")] = [0.2, 0.2]
    paper = heldout.gains_table(made_up_results(values)).set_index(["algo", "baseline", "metric"])
    assert paper.loc[("cd_maddpg", "ddpg_single", "success"), "estimate"] == pytest.approx(0.2 - 0.6)  # selected - selected
    assert paper.loc[("cd_maddpg", "maddpg", "min_horizontal_distance_m"), "estimate"] == pytest.approx(0.6 - 0.2)
    assert np.isnan(paper.loc[("cd_maddpg", "ddpg_single", "success"), "detectable"])  # CD-MADDPG's seeds have no spread
    assert ("cd_maddpg", "today", "success") not in paper.index  # its today's run has not been trained
    lines = heldout.gains_lines(paper.reset_index())
    assert "| CD-MADDPG selected | DDPG-Single selected | -40 [" in lines and "| - | " in lines


def test_the_peer_verdict_measures_the_selected_ddpg_single_against_the_better_peer():

    def gains(ddpg_estimate, td3_estimate, detectable=0.5):
        rows = [
            {
                "algo": "ddpg_single",
                "baseline": peer,
                "metric": metric,
                "estimate": estimate,
                "ci_low": estimate - 0.2,
                "ci_high": estimate + 0.2,
                "detectable": detectable,
            }
            for peer, estimate in (("sb3_ddpg", ddpg_estimate), ("sb3_td3", td3_estimate))
            for metric in ("success", "min_horizontal_distance_m")
        ]
        return pd.DataFrame(rows + [{"algo": "maddpg", "baseline": "today", "metric": "success", "estimate": -0.9}])

    ahead = heldout.peer_verdict(gains(0.3, 0.4))
    assert "(SB3 DDPG, the higher mean success)" in ahead and "is at least as good as it" in ahead
    assert "+30 [+10, +50] points, a difference smaller than the 50 points" in ahead
    behind = heldout.peer_verdict(gains(0.3, -0.6))
    assert "(SB3 TD3, the higher mean success)" in behind and "falls short of it" in behind
    assert "-60 [-80, -40] points, a difference larger than the 50 points" in behind
    assert heldout.peer_verdict(gains(0.3, 0.4)[lambda g: g["algo"] == "maddpg"]) == ""  # no peer trained yet


def test_the_readme_sentence_gives_each_learners_heldout_success_under_both_configurations(tmp_path):

    assert heldout.heldout_sentence(tmp_path) == ""  # no held-out table yet
    rows = [
        ("ddpg_single", "today", "ddpg_single", 0.06),
        ("ddpg_single", "selected", "ddpg_single", 0.44),
        ("ddpg_single", "selected", "sb3_td3", 0.05),
        ("maddpg", "today", "maddpg", 0.1),
    ]
    table = pd.DataFrame(
        [
            {"algo": a, "config": c, "entrant": e, "metric": m, "mean": v, "n": 5}
            for a, c, e, v in rows
            for m, _ in heldout.HELDOUT_MEASURES
        ]
    )
    table.to_csv(tmp_path / "tuning_heldout.csv", index=False)
    sentence = heldout.heldout_sentence(tmp_path)
    assert "DDPG-Single today 6%, selected 44%; MADDPG today 10%; beside the selected DDPG-Single, SB3 TD3 5%." in sentence
    assert "CD-MADDPG" not in sentence and "SB3 DDPG" not in sentence and "Between" not in sentence
    contrast = {"algo": "cd_maddpg", "entrant": "cd_maddpg", "baseline": "ddpg_single", "detectable": 0.5, "p_permutation": 0.01}
    pd.DataFrame(
        [
            {**contrast, "metric": "success", "estimate": -0.6, "ci_low": -0.8, "ci_high": -0.4},
            {**contrast, "metric": "min_horizontal_distance_m", "estimate": 0.02, "ci_low": 0.0, "ci_high": 0.04},
            {**contrast, "baseline": "today", "metric": "success", "estimate": 0.3, "ci_low": 0.1, "ci_high": 0.5},
        ]
    ).to_csv(tmp_path / "tuning_gains.csv", index=False)
    sentence = heldout.heldout_sentence(tmp_path)  # the paper's comparison only, in success
    assert sentence.endswith(
        "Between the selected configurations (not in the tuning protocol; pre-registered later as the ablations' C1 and "
        "C2), success: CD-MADDPG minus "
        "DDPG-Single -60 [-80, -40] points (permutation p = 0.01; larger than the 50 points these seeds would flag with "
        "80% power)."
    )


def test_the_compute_left_counts_the_missing_trials_and_heldout_runs_at_each_studys_median(monkeypatch):
    from harness.analysis import tuning as analysis

    monkeypatch.setattr(protocol, "TRIALS", 4)
    trials = pd.DataFrame(
        [("maddpg", "complete", 0.2), ("maddpg", "complete", 0.4), ("maddpg", "pruned", 0.05)]
        + [("ddpg_single", "complete", 0.1)] * 4,
        columns=["algo", "state", "core_hours"],
    )
    checked = pd.DataFrame(
        {
            "algo": ["ddpg_single"] * 3,
            "config": ["today", "selected", "selected"],
            "entrant": ["ddpg_single", "ddpg_single", "sb3_td3"],
        }
    )
    line = analysis.remaining_line(trials, checked)
    # maddpg: 1 trial and 2 runs of 5/3 trials at its median 0.3 (pruned trials are not timed); ddpg_single: nothing left
    assert line.startswith(
        f"Left: {1 + 4 + 4} trials and {2 + 2 + 2} held-out runs, about {(1 + 2 * 5 / 3) * 0.3:.1f} core-hours"
    )
    assert line.endswith(
        "not counting DDPG's 4 trials and 2 runs, CD-MADDPG's 4 trials and 2 runs (no complete trial to time yet)."
    )
    done = pd.DataFrame({"algo": a, "state": "complete", "core_hours": 0.1} for a in protocol.ALGORITHMS for _ in range(4))
    everything = pd.DataFrame({"algo": a, "config": c, "entrant": a} for a in protocol.ALGORITHMS for c in ("today", "selected"))
    assert analysis.remaining_line(done, everything) == ""


def test_the_compute_spent_adds_each_learners_heldout_runs_to_its_search_and_counts_the_peers_apart():
    from harness.analysis import tuning as analysis

    trials = pd.DataFrame([("maddpg", 0.2), ("maddpg", 0.4), ("ddpg_single", 0.1)], columns=["algo", "core_hours"])
    checked = pd.DataFrame(
        [
            {"algo": a, "config": c, "run": r, "entrant": e, "metric": m, "core_hours": h}
            for a, c, r, e, h in [
                ("ddpg_single", "today", "tune_test", "ddpg_single", 0.2),
                ("ddpg_single", "selected", "tune_test-ddpg_single-013", "ddpg_single", 0.1),
                ("ddpg_single", "selected", "tune_test-ddpg_single-013", "sb3_td3", 0.3),
                ("maddpg", "today", "tune_test", "maddpg", 0.5),
            ]
            for m in ("success", "min_horizontal_distance_m")  # one row per metric: each run counted once
        ]
    )
    assert analysis.spent_line(trials, checked, complete=False).startswith("Spent so far (core-hours")
    line = analysis.spent_line(trials, checked, complete=True)
    assert line.startswith("Spent (core-hours")
    assert "DDPG 0.0 + 0.0, DDPG-Single 0.1 + 0.3, MADDPG 0.6 + 0.5, CD-MADDPG 0.0 + 0.0" in line
    assert line.endswith("the SB3 peers 0.3; 1.8 in all.")  # 0.7 searching + 1.1 held out


def test_a_trials_late_success_and_distance_are_its_last_evaluations_that_every_seed_reached():

    rows = [
        (0, seed, episode, 0, success, distance)
        for seed, episode, success, distance in [
            (1, 100, 0.0, 0.30),
            (1, 200, 0.2, 0.10),
            (1, 300, 0.4, 0.05),
            (1, 400, 0.6, 0.03),
            (2, 100, 0.0, 0.20),
            (2, 200, 0.0, 0.10),
            (2, 300, 0.2, 0.07),
            (2, 400, 0.4, 0.05),
            (2, 500, 1.0, 0.00),
        ]
    ]  # seed 2 evaluated once more than seed 1 (a trial pruned between their evaluations): that one is left out
    evals = pd.DataFrame(rows, columns=["trial", "seed", "episode", "env_steps", "success_rate", "min_horizontal_distance_m"])
    late = late_means(evals).loc[0]
    assert late["success_rate"] == pytest.approx(((0.2 + 0.4 + 0.6) / 3 + (0.0 + 0.2 + 0.4) / 3) / 2)
    assert late["min_horizontal_distance_m"] == pytest.approx(((0.10 + 0.05 + 0.03) / 3 + (0.10 + 0.07 + 0.05) / 3) / 2)
    assert late_means(evals.iloc[:0]).empty


def test_the_early_trials_of_every_committed_study_share_their_knob_values_and_are_shown_side_by_side():
    """Each trial's sampler is seeded by its number alone, so trial N < STARTUP_TRIALS draws the same shared knob
    values for every learner; the paired table rests on that, and keeps only trials where it holds."""
    from harness.analysis import tuning as analysis
    from harness.store import TABLES_DIR

    committed = pd.read_csv(TABLES_DIR / "tuning_trials.csv")
    early = committed[committed.trial < protocol.STARTUP_TRIALS]
    assert len(analysis.paired_trials(committed)) == len(early)
    changed = committed.copy()
    changed.loc[(changed.algo == early.algo.iloc[0]) & (changed.trial == 1), "knob_tau"] = 0.049
    assert 1 not in set(analysis.paired_trials(changed).trial) and 0 in set(analysis.paired_trials(changed).trial)
    lines = analysis.paired_lines(committed)
    if early.algo.nunique() > 1:
        assert "| 0 (today) | " in lines and lines.count("\n| ") == early.trial.nunique() + 1


def test_the_tune_command_refuses_what_the_protocol_does_not_cover(capsys):
    with pytest.raises(SystemExit):
        main(["tune", "--algos", "maddpg_td_per"])
    assert "tuning study covers" in capsys.readouterr().err
    assert main(["tune", "--algos", "ddpg", "--trials", "0"]) == 2


@pytest.mark.parametrize("algo", protocol.ALGORITHMS)
def test_the_committed_study_follows_the_preregistration(algo):
    """Every committed trial: knob values inside the space, trial 0 today's configuration, no more trials than
    pre-registered, and every score in the journal equal to the score of its committed evaluations."""
    path = tune.journal_path(TUNING_ROOT, algo)
    if not path.exists():
        pytest.skip(f"no committed tuning study of {algo} yet")
    from harness.study import load_study

    before = path.read_bytes()
    everything = load_study(TUNING_ROOT, algo).trials  # a study in progress was committed with its trial running
    assert path.read_bytes()[: len(before)] == before  # reading a study writes nothing (a running study may append)
    assert 1 <= len(everything) and sum(t.state.is_finished() for t in everything) <= protocol.TRIALS
    assert everything[0].params == pytest.approx(tune.todays_params(algo, load_run_config(protocol.PROFILE)))
    space = {k.name: k for k in protocol.space(algo)}
    evals = load_evaluations(TUNING_ROOT, algo)
    for trial in everything:
        assert set(trial.params) == set(space) and all(space[k].contains(v) for k, v in trial.params.items())
        if not trial.state.is_finished():
            continue
        scores = intermediate_scores(evals[evals.trial == trial.number])
        assert dict(zip(scores.index.astype(int), scores)) == pytest.approx(trial.intermediate_values)
        if trial.state != optuna.trial.TrialState.FAIL:
            assert trial.value == pytest.approx(scores.iloc[-1])


@pytest.mark.parametrize("algo", protocol.ALGORITHMS)
def test_every_committed_study_is_whole_and_its_pruning_replays_from_its_csvs(algo):
    from harness.analysis.tuning import study_problems

    assert study_problems(TUNING_ROOT, algo) == []


def _drop_last_trial(source: Path, target: Path) -> int:
    """A copy of one study with its last trial removed: its journal entries (its creation and every line naming its
    id) and its evaluations CSV. Returns the dropped trial's number."""
    shutil.copytree(source, target)
    lines = (target / "journal.log").read_text().splitlines()
    created = [i for i, line in enumerate(lines) if json.loads(line)["op_code"] == 4]
    number = len(created) - 1
    kept = [line for i, line in enumerate(lines) if i != created[-1] and json.loads(line).get("trial_id") != number]
    (target / "journal.log").write_text("\n".join(kept) + "\n")
    (target / f"trial_{number:03d}.csv").unlink()
    return number


def test_a_study_with_a_dropped_trial_is_not_whole(tmp_path):
    """The audit's case: a trial removed with its journal entries and its CSV, so journal and CSVs still agree."""
    from harness.analysis.tuning import study_problems
    from harness.study import load_study

    number = _drop_last_trial(TUNING_ROOT / "ddpg_single", tmp_path / "ddpg_single")
    assert len(load_study(tmp_path, "ddpg_single").trials) == number  # the copy loads: only the count is wrong
    assert study_problems(tmp_path, "ddpg_single") == [
        f"ddpg_single: {number} finished of {number} trials; the protocol has {protocol.TRIALS}"
    ]
    (tmp_path / "ddpg_single" / "trial_003.csv").unlink()
    assert "ddpg_single: evaluation CSVs of trials" in study_problems(tmp_path, "ddpg_single")[1]


def test_the_pruner_replay_is_optunas_median_rule():
    """Five complete trials, then a sixth whose best score so far is below their median at the warm-up evaluation."""
    from harness.analysis.tuning import replayed_outcomes

    warm = protocol.PRUNER_WARMUP_EPISODES
    steps = [warm - 300, warm, warm + 300]
    scores = {n: pd.Series([0.1 * n, 0.1 * n, 0.1 * n], index=steps) for n in range(5)}  # medians 0.2
    scores[5] = pd.Series([0.5, 0.15, 0.1], index=steps)  # best so far 0.5 at the warm-up: goes on
    scores[6] = pd.Series([0.1, 0.15, 0.3], index=steps)  # best so far 0.15 < 0.2 at the warm-up: pruned there
    scores[7] = pd.Series([0.9, 0.0, 0.0], index=steps[:1] + [warm + 10, warm + 20])  # no complete trial has these
    early = {n: scores[n] for n in range(4)} | {4: pd.Series([0.0, 0.0, 0.0], index=steps)}
    outcomes = replayed_outcomes(scores)
    assert [outcomes[n] for n in range(5)] == [("complete", warm + 300)] * 5
    assert outcomes[5] == ("complete", warm + 300) and outcomes[6] == ("pruned", warm) and outcomes[7] == ("complete", warm + 20)
    assert replayed_outcomes(early)[4] == ("complete", warm + 300)  # fewer than 5 complete trials before it: never pruned


def test_a_second_matching_heldout_folder_leaves_the_committed_reading_unchanged(tmp_path):
    """An ablation arm stored as ``tune_test-maddpg-015`` is never read in place of the selected MADDPG (trial 9); with
    the selected run gone, it is refused rather than read."""
    from harness.analysis import verdict
    from harness.store import RUNS_DIR, TABLES_DIR, write_csv

    runs = tmp_path / "runs"
    runs.mkdir()
    for folder in RUNS_DIR.glob(f"{protocol.TEST_PROFILE}*"):  # copies: a store refuses links (about 20 MB)
        shutil.copytree(folder, runs / folder.name)
    selected = verdict.selected_trials(TABLES_DIR)
    shutil.copytree(RUNS_DIR / f"tune_test-maddpg-{selected['maddpg']:03d}", runs / "tune_test-maddpg-999")
    table = heldout.heldout_table(heldout.heldout_results(runs, selected), heldout.heldout_core_hours(runs, selected))
    write_csv(tmp_path / "tuning_heldout.csv", table)
    assert (tmp_path / "tuning_heldout.csv").read_text() == (TABLES_DIR / "tuning_heldout.csv").read_text()
    shutil.rmtree(runs / f"tune_test-maddpg-{selected['maddpg']:03d}")
    with pytest.raises(ValueError, match="tune_test-maddpg-999 of maddpg, none of them the selected trial's"):
        heldout.heldout_results(runs, selected)


def test_no_tuning_seed_or_target_is_shared_with_a_profile_a_result_is_judged_on(env):
    """Selection never saw what it is judged on: the tuning seeds (and so every episode seed) and evaluation targets
    are apart from `tune_test` (its seeds and the extension seeds the ablation issue adds), `paper` and `paper_tuned`
    (which shares `paper`'s seeds and targets on purpose: tuned and default runs of a learner share their seeds)."""
    from harness import paper_tuned
    from harness.run.rollout import evaluation_targets

    tune_cfg, paper_cfg = load_run_config(protocol.PROFILE), load_run_config("paper")
    judged = {"tune_test": load_run_config(protocol.TEST_PROFILE), "paper": paper_cfg}
    judged_seeds = {
        "tune_test": set(protocol.TEST_SEEDS) | set(range(2005, 2010)),
        "paper": set(paper_cfg.train.seed_range),
        "paper_tuned": set(paper_tuned.SEEDS),
    }
    assert judged_seeds["paper_tuned"] == judged_seeds["paper"]
    for name, seeds in judged_seeds.items():
        assert not set(protocol.SEEDS) & seeds, name
    tune_targets = {tuple(t) for t in evaluation_targets(env, tune_cfg.train.eval_episodes, tune_cfg.train.eval_seed)}
    for name, config in judged.items():
        assert config.train.eval_seed != tune_cfg.train.eval_seed, name
        targets = {tuple(t) for t in evaluation_targets(env, config.train.eval_episodes, config.train.eval_seed)}
        assert not tune_targets & targets, name
