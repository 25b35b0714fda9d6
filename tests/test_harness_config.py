"""Profiles and overrides: typed, frozen, and refusing unknown keys and wrong types by name."""

import argparse
import dataclasses

import numpy as np
import pytest
from harness_helpers import harness_cli

from harness.__main__ import build_parser
from harness.cli.options import parse_algos, parse_seeds
from harness.config import available_profiles, load_run_config, parse_override


def test_every_profile_loads_and_is_frozen():
    assert {"smoke", "quick", "paper"} <= set(available_profiles())
    for profile in available_profiles():
        config = load_run_config(profile)
        assert config.profile == profile
        with pytest.raises(dataclasses.FrozenInstanceError):
            config.train.episodes = 1


def test_profile_budgets_are_ordered():
    smoke, quick, paper = (load_run_config(p).train for p in ("smoke", "quick", "paper"))
    assert smoke.episodes < quick.episodes < paper.episodes
    assert quick.seeds >= 5 and paper.seeds >= 10


def test_overrides_are_parsed_as_toml_and_applied():
    config = load_run_config("quick", ["learner.hidden_sizes=[32, 32]", "env.control_mode=dynamic", "train.episodes=7"])
    assert config.learner.hidden_sizes == (32, 32)
    assert config.env.control_mode == "dynamic"
    assert config.train.episodes == 7
    assert parse_override("learner.gamma=0.9") == ("learner", "gamma", 0.9)


@pytest.mark.parametrize(
    "override, message",
    [
        ("learner.lr=0.1", "unknown key.*lr"),
        ("train.episodes=ten", "TrainConfig.episodes"),
        ("learner.batch_size=2.5", "LearnerConfig.batch_size"),
        ("env.success_angle_deg=-1", "success_angle_deg"),
        ("model.width=3", "unknown section 'model'"),
        ("episodes=3", "section.key=value"),
    ],
)
def test_bad_overrides_are_refused_naming_the_key(override, message):
    with pytest.raises(ValueError, match=message):
        load_run_config("smoke", [override])


def test_unknown_profile_is_refused():
    with pytest.raises(ValueError, match="unknown profile 'huge'; available: paper, .*quick, .*smoke"):
        load_run_config("huge")


def test_a_profile_extends_another_and_cycles_are_refused(tmp_path, monkeypatch):
    import harness.config

    monkeypatch.setattr(harness.config, "CONFIG_DIR", tmp_path)
    (tmp_path / "base.toml").write_text("[train]\nepisodes = 7\nseeds = 2\n[learner]\ngamma = 0.9\n")
    (tmp_path / "child.toml").write_text('extends = "base"\n[train]\nseeds = 3\n[env]\nmax_episode_steps = 20\n')
    child = load_run_config("child")
    assert (child.profile, child.train.episodes, child.train.seeds) == ("child", 7, 3)
    assert child.learner.gamma == 0.9 and child.env.max_episode_steps == 20
    (tmp_path / "base.toml").write_text('extends = "child"\n')
    with pytest.raises(ValueError, match="cycle: child -> base -> child"):
        load_run_config("child")


def test_variant_profiles_change_only_what_they_say():
    quick = load_run_config("quick").to_dict()
    dense = load_run_config("quick_dense").to_dict()
    assert dense["learner"].pop("train_every") == 4 and quick["learner"].pop("train_every") == 10
    assert {k: v for k, v in dense.items() if k != "profile"} == {k: v for k, v in quick.items() if k != "profile"}


def test_round_trip_through_a_dict():
    from harness.config import RunConfig

    config = load_run_config("quick")
    assert RunConfig.from_dict(config.to_dict()) == config


def test_seed_and_algorithm_arguments():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0-1,7") == [0, 1, 7]
    assert parse_algos("all") == ["ddpg", "ddpg_single", "maddpg", "cd_maddpg"]
    assert parse_algos("maddpg,all") == ["maddpg", "ddpg", "ddpg_single", "cd_maddpg"]
    for bad in ("4-1", "a", "1,1"):
        with pytest.raises(Exception, match="seeds"):
            parse_seeds(bad)
    with pytest.raises(Exception, match="unknown algorithm 'td3'"):
        parse_algos("td3")


def test_every_committed_profile_states_every_env_and_learner_value_it_ran_with():
    """Changing a default in EnvConfig or LearnerConfig must never change what a committed profile means: each
    profile (or the profile it extends) writes every field out (issue 14, point 1)."""
    import dataclasses
    import tomllib

    from algorithms import LearnerConfig
    from envs import EnvConfig
    from harness.config import CONFIG_DIR, available_profiles

    def tables(name: str) -> dict:
        raw = tomllib.loads((CONFIG_DIR / f"{name}.toml").read_text())
        base = tables(raw["extends"]) if "extends" in raw else {}
        return {s: {**base.get(s, {}), **raw.get(s, {})} for s in ("env", "learner")}

    for name in available_profiles():
        written = tables(name)
        for section, kind in (("env", EnvConfig), ("learner", LearnerConfig)):
            missing = {f.name for f in dataclasses.fields(kind)} - set(written[section])
            assert not missing, f"configs/{name}.toml leaves [{section}] {sorted(missing)} to the defaults"


def test_the_collision_reward_is_a_knob_of_its_own_and_a_crash_never_pays():
    import pytest

    from envs import EnvConfig
    from envs.task import step_reward
    from harness.store import config_hash

    default = load_run_config("paper")
    assert default.env.collision_reward == -110.0 and "collision_reward_value" not in default.env.to_dict()
    tuned = load_run_config("paper", ["env.collision_reward_value=-30.0"])
    assert tuned.env.collision_reward == -30.0 and config_hash(tuned.to_dict()) != config_hash(default.to_dict())
    # only the learning signal moves: the success rule and the step rewards of a non-crash are the same
    assert tuned.env.success_horizontal_m == default.env.success_horizontal_m
    from envs.task import Metrics

    m = Metrics(np.array(0.1), np.array(0.05), np.array(5.0))
    no, yes = np.array(False), np.array(True)
    assert step_reward(m, no, no, tuned.env) == step_reward(m, no, no, default.env)
    assert step_reward(m, no, yes, tuned.env) == -30.0
    # with gamma 0.95 wandering for 100 steps costs at most -19.9: -15 would make a crash pay
    with pytest.raises(ValueError, match="a crash would pay"):
        load_run_config("paper", ["env.collision_reward_value=-15.0"])
    with pytest.raises(ValueError, match="collision_reward_value"):
        EnvConfig(collision_reward_value=5.0)


def test_the_papers_task_is_a_typed_subset_of_the_env_configs_fields_and_the_paper_profile_runs_it():
    import dataclasses

    from envs.config import EnvConfig
    from harness.analysis import paper as paper_numbers

    env_fields = {f.name: f.type for f in dataclasses.fields(EnvConfig)}
    for field in dataclasses.fields(paper_numbers.TASK):
        assert env_fields.get(field.name) == field.type, field.name
    env = load_run_config("paper").env
    assert paper_numbers.task_differences(env) == []
    eased = paper_numbers.task_differences(dataclasses.replace(env, success_horizontal_m=0.1, target_xy_low=(0.3, 0.2)))
    assert eased == [
        "success_horizontal_m = 0.1 (paper's task: 0.025)",
        "target_xy_low = [0.3, 0.2] (paper's task: [0.2, 0.2])",
    ]


def test_the_tuning_profiles_are_the_papers_task_on_seeds_and_targets_of_their_own():
    from envs import UR5SuctionEnv
    from harness.analysis import paper as paper_numbers
    from harness.run.rollout import evaluation_targets
    from harness.store import config_hash

    tune, test, paper = load_run_config("tune"), load_run_config("tune_test"), load_run_config("paper")
    for config in (tune, test):
        assert paper_numbers.task_differences(config.env) == []
        assert config.env == paper.env and config.train.episodes == 3000
    # the paper's learner settings, its schedules as the same fractions of the (nominal) budget
    paper_steps, tune_steps = 20_000 * 100, 3000 * 100
    assert (
        tune.learner
        == test.learner
        == paper.learner.replace(
            noise_decay_steps=paper.learner.noise_decay_steps * tune_steps // paper_steps,
            per_beta_steps=paper.learner.per_beta_steps * tune_steps // paper_steps,
        )
    )
    assert tune.train.seed_range == [1000, 1001, 1002] and test.train.seed_range == [2000, 2001, 2002, 2003, 2004]
    seeds = [set(c.train.seed_range) for c in (tune, test, paper)]
    assert not (seeds[0] & seeds[1] or seeds[0] & seeds[2] or seeds[1] & seeds[2])
    environment = UR5SuctionEnv(tune.env)
    try:
        targets = [evaluation_targets(environment, c.train.eval_episodes, c.train.eval_seed) for c in (tune, test, paper)]
    finally:
        environment.close()
    for i, j in ((0, 1), (0, 2), (1, 2)):  # no evaluation target in common
        assert np.min(np.linalg.norm(targets[i][:, None] - targets[j][None], axis=-1)) > 0
    assert "first_seed" not in paper.to_dict()["train"] and config_hash(tune.to_dict()) != config_hash(paper.to_dict())


def test_every_commands_help_states_each_default_once_and_never_as_none():
    """``--help`` of each subcommand: no option reads "(default: None)", and one whose help says its default gets no second."""
    commands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in commands.choices.items():
        text = " ".join(parser.format_help().split())
        assert "(default: None)" not in text, name
        for action in parser._actions:
            if action.help and "default" in action.help:
                assert " ".join(action.help.split()) + " (default:" not in text, (name, action.dest)


def test_run_settings_that_cannot_work_are_refused_when_built():
    from harness.config import load_run_config

    for override, message in (
        ("train.eval_seed=-1", "eval_seed=-1: must be >= 0"),
        ("learner.device='cuda'", "no usable CUDA device"),
    ):
        with pytest.raises(ValueError, match=message):
            load_run_config("smoke", [override])


def test_a_profile_name_cannot_reach_outside_and_a_bad_toml_is_named(tmp_path):
    escape = harness_cli("aggregate", "--profile", "../../elsewhere/x")
    assert escape.returncode == 2 and "a name is up to 100 letters, digits" in escape.stderr
    broken = tmp_path / "mine.toml"
    broken.write_text("[train\nepisodes = 3\n")
    bad = harness_cli("run", "--profile", broken, "--dry-run")
    assert bad.returncode == 2 and str(broken) in bad.stderr and "not valid TOML" in bad.stderr
    broken.write_text('extends = "smoke"\n[train]\nepisodes = 3\ncheckpoint_every = 1\n')
    plan = harness_cli("run", "--profile", broken, "--dry-run", "--root", tmp_path / "runs")
    assert plan.returncode == 0 and str(tmp_path / "runs" / "mine" / "ddpg" / "seed_0") in plan.stdout
