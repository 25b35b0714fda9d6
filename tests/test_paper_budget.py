"""The paper-budget protocol (harness/paper_budget.py): pinned and committed before its trials, the same for every
entrant, seeds disjoint from every earlier study's, its rules (rung score, promotion, selection, censoring), its cost
estimate as generated, and its reading on a made-up store."""

import hashlib
import math
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from harness_helpers import fake_trial

from harness import paper_budget as plan
from harness import protocol
from harness.analysis.readings import paper_budget as reading
from harness.config import load_run_config
from harness.space import defaults, load_space, overrides, sample

ROOT = Path(__file__).resolve().parents[1]
PAPER_BUDGET_SHA256 = "3acfeb3d602b805bd2aa400c4c00f7c19c298f2eb378ba0835305311c7a85db9"


def test_the_protocol_is_pinned():
    assert hashlib.sha256((ROOT / "harness" / "paper_budget.py").read_bytes()).hexdigest() == PAPER_BUDGET_SHA256


def _first_commit(path: str) -> str:
    log = subprocess.run(["git", "log", "--format=%H", "--diff-filter=A", "--", path], cwd=ROOT, capture_output=True, text=True)
    return log.stdout.split()[-1] if log.returncode == 0 and log.stdout.split() else ""


PRECEDING = (
    "harness/paper_budget.py",
    "harness/run/enter.py",
    "harness/analysis/readings/paper_budget.py",
    "harness/space.py",
    "configs/paper_budget.toml",
    "configs/paper_budget_search.toml",
)


def test_the_protocol_its_runner_reading_and_preregistration_precede_every_trial_of_it():
    """From git history: the commit that added each of these (and the section in paper_repro.md) is an ancestor of
    the commit that added the first search record or reading run of any entrant; each entrant's space file comes
    before its own first trial. (A clone without history checks nothing here; the pin above still holds.)"""
    firsts = {path: _first_commit(path) for path in PRECEDING}
    log = subprocess.run(
        ["git", "log", "--format=%H", "-S", "BEGIN generated:paper_budget_preregistration", "--", "paper_repro.md"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    if not all(firsts.values()) or log.returncode != 0 or not log.stdout.split():
        return
    firsts["paper_repro.md section"] = log.stdout.split()[-1]
    for learner, space in plan.ENTRANTS:
        entrant = reading.entrant_id(learner)
        trials = [_first_commit(f"results/{plan.NAME}/{entrant}"), _first_commit(f"results/runs/{reading.run_of(entrant)}")]
        for trial in filter(None, trials):
            for what, commit in {**firsts, space: _first_commit(space)}.items():
                assert commit and trial != commit, f"{what} was committed with or after {entrant}'s first trial"
                ancestor = subprocess.run(["git", "merge-base", "--is-ancestor", commit, trial], cwd=ROOT)
                assert ancestor.returncode == 0, f"{what} ({commit}) does not precede {entrant}'s first trial ({trial})"


def test_every_entrant_shares_the_trial_count_rungs_seeds_targets_and_sampler():
    from harness.run.enter import Entrant, trial_config

    seen = set()
    for learner, space in plan.ENTRANTS:
        entrant = Entrant(learner, load_space(ROOT / space))
        config = trial_config(entrant, 0)
        seen.add(
            (
                entrant.trials,
                entrant.rungs,
                tuple(config.train.seed_range),
                config.train.eval_seed,
                config.train.episodes,
                config.train.eval_every,
                config.train.eval_episodes,
            )
        )
    assert seen == {
        (plan.TRIALS, plan.RUNGS, plan.TUNING_SEEDS, plan.SEARCH_EVAL_SEED, plan.EPISODES, plan.EVAL_EVERY, plan.EVAL_TARGETS)
    }


def test_the_profiles_are_the_protocols_and_its_seeds_are_new():
    search, read = load_run_config(plan.SEARCH_PROFILE), load_run_config(plan.READING_PROFILE)
    assert tuple(read.train.seed_range) == plan.READING_SEEDS and read.train.eval_seed == plan.READING_EVAL_SEED
    assert tuple(search.train.seed_range) == plan.TUNING_SEEDS and search.train.eval_seed == plan.SEARCH_EVAL_SEED
    assert search.learner == read.learner and search.env == read.env and read.learner.update == plan.UPDATE
    assert (read.train.episodes, read.train.eval_every, read.train.eval_episodes) == (
        plan.EPISODES,
        plan.EVAL_EVERY,
        plan.EVAL_TARGETS,
    )
    assert read.env == load_run_config("paper").env  # the paper's task
    training = set(plan.TUNING_SEEDS) | set(plan.READING_SEEDS)
    assert not training & set(plan.USED_SEEDS["training"]) and not set(plan.TUNING_SEEDS) & set(plan.READING_SEEDS)
    assert not {plan.SEARCH_EVAL_SEED, plan.READING_EVAL_SEED} & set(plan.USED_SEEDS["evaluation"])
    assert plan.SAMPLER_SEED not in plan.USED_SEEDS["sampler"]
    used = {load_run_config(p).train.eval_seed for p in ("paper", "tune", "tune_test")} | {protocol.SAMPLER_SEED}
    assert used <= set(plan.USED_SEEDS["evaluation"]) | set(plan.USED_SEEDS["sampler"])


@pytest.mark.parametrize("algo", protocol.ALGORITHMS)
def test_the_casts_spaces_are_the_tuning_studys(algo):
    space, config = load_space(ROOT / "spaces" / f"{algo}.toml"), load_run_config(plan.SEARCH_PROFILE)
    assert [(k.knob.name, k.knob.kind, k.knob.low, k.knob.high, k.knob.choices) for k in space.knobs] == [
        (k.name, k.kind, k.low, k.high, k.choices) for k in protocol.space(algo)
    ]
    for trial in range(1, 6):
        values = sample(space, plan.SAMPLER_SEED, trial)
        expected = protocol.knob_overrides(
            values, config.train.episodes, config.env.max_episode_steps, config.env.max_step_penalty
        )
        assert sorted(overrides(space, values, config)) == sorted(expected)
    assert defaults(space, config)["noise_decay_fraction"] == 0.25  # the paper profile's 500,000 of 2,000,000 steps


def test_rung_scores_promotion_and_selection():
    rows = {3000: [(0, 0.0, 0.3), (500, 0.2, 0.1), (1000, 0.4, 0.05), (1500, 0.6, 0.03), (2000, 0.8, 0.02), (2500, 1.0, 0.0)]}
    want = sum(s + 0.5 * min(1, max(0, 1 - d / 0.3)) for _, s, d in rows[3000][1:5]) / 4
    assert plan.rung_score(rows, 2000) == pytest.approx(want)
    assert math.isnan(plan.rung_score(rows, 6000))  # not reached
    scores = {0: 0.1, 1: 0.9, 2: 0.5, 3: 0.9, 4: -math.inf, 5: 0.2}
    assert plan.promoted(scores, 0, 6) == [0, 1, 3]  # the best two (a tie to the lower number) and the default
    assert plan.promoted({0: -math.inf, 1: 0.3, 2: 0.4}, 1, 6) == [2]  # a diverged default does not go on
    assert plan.selected({0: 0.7, 2: 0.7}) == 0 and plan.selected({0: -math.inf}) is None
    assert [plan.keep(i, 9) for i in (0, 1)] == [3, 1] and [plan.keep(i, 6) for i in (0, 1)] == [2, 1]


def test_episodes_to_ninety_percent_is_censored_at_the_budget():
    marks = list(range(0, 20_001, 500))
    learns = [min(1.0, e / 5000) for e in marks]  # at 1.0 from 5,000: the last-4 mean reaches 0.9 at 5,500? see below
    never = [0.5 for _ in marks]
    evals = pd.DataFrame(
        [{"seed": 1, "episode": e, "success_rate": v} for e, v in zip(marks, learns)]
        + [{"seed": 2, "episode": e, "success_rate": v} for e, v in zip(marks, never)]
    )
    table = reading.episodes_to_success(evals).set_index("seed")
    rolling = pd.Series(learns).rolling(4).mean()
    assert table.loc[1, "episodes"] == marks[int((rolling >= 0.9).idxmax())] and not table.loc[1, "censored"]
    assert table.loc[2, "episodes"] == plan.EPISODES and table.loc[2, "censored"]
    assert math.isinf(reading.censored_median(table.reset_index()))  # half censored: "> 20,000"
    three = pd.DataFrame({"seed": [1, 2, 3], "episodes": [4000, 6000, 20_000], "censored": [False, False, True]})
    assert reading.censored_median(three) == 6000


def test_the_estimate_and_the_cut_are_as_generated():
    total = reading.estimated_total(ROOT, plan.DESIGNED_TRIALS)
    assert round(total, 1) == plan.ESTIMATED_CORE_HOURS_AT_DESIGN
    assert (plan.TRIALS == plan.CUT_TRIALS) == (total > plan.BUDGET_CORE_HOURS)


def test_the_preregistration_section_is_generated_from_the_protocol():
    from harness.analysis.report import replace_section

    text = (ROOT / "paper_repro.md").read_text()
    assert replace_section(text, "paper_budget_preregistration", reading.preregistration_section(ROOT)) == text


def _store(root: Path, success: dict[str, float], skip: tuple[str, int] | None = None) -> None:
    marks = list(range(0, 41))
    for e in reading.ENTRANT_IDS:
        for seed in plan.READING_SEEDS:
            if skip == (e, seed):
                continue
            rate = success[e] + 0.02 * (seed % 3)
            evals = pd.DataFrame({"episode": marks, "success_rate": [rate * min(1.0, m / 10) for m in marks]})
            evals = evals.assign(
                min_horizontal_distance_m=0.02,
                **{m: 0.0 for m in ("return", "final_horizontal_distance_m", "final_angle_deg", "final_height_m")},
            )
            episodes = pd.DataFrame(
                {"episode": range(1, 41), "success": 0.0, "min_horizontal_distance_m": 0.02 + 0.01 * (1 - success[e])}
            )
            episodes = episodes.assign(
                **{m: 0.0 for m in ("return", "final_horizontal_distance_m", "final_angle_deg", "final_height_m")}
            )
            run = reading.run_of(e)
            fake_trial(
                root / run / e / f"seed_{seed}",
                {"algo": e, "seed": seed, "profile": run, "wall_time_s": 60.0, "cpu_kind": "a made-up kind"},
                episodes,
                evals,
            )


def test_the_reading_waits_for_every_entrant_then_reads_its_families(tmp_path):
    root, tables = tmp_path / "runs", tmp_path / "tables"
    tables.mkdir()
    levels = {"ddpg": 0.5, "ddpg_single": 0.3, "maddpg": 0.95, "cd_maddpg": 0.95, "td3_single": 0.6}
    _store(root, levels, skip=("td3_single", 4009))
    assert reading.write_reading(root, tables, None, tmp_path / "search") == []
    assert "| ddpg | 0 | 10 of 10 |" in reading.reading_section(tables, root, tmp_path / "search").replace("DDPG", "ddpg")
    _store(root, levels)
    names = [p.name for p in reading.write_reading(root, tables, None, tmp_path / "search")]
    assert names == [f"paper_budget_{n}" for n in ("leaderboard.csv", "leaderboard.md", "contrasts.csv", "contrasts.md")]
    table = pd.read_csv(tables / "paper_budget_contrasts.csv").set_index("id")
    assert set(table["family"].dropna()) == set(plan.FAMILIES)
    assert table.loc["P1", "paper"] == 0.19 and table.loc["P1", "word"] == "direction as the paper's, larger"
    assert table.loc["maddpg-ddpg_single:success", "word"] == "better"
    family = table[table["family"] == "vs DDPG-Single"]
    assert len(family) == 8 and (family["p_holm"] >= family["p_permutation"]).all()
    board = pd.read_csv(tables / "paper_budget_leaderboard.csv").set_index("entrant")
    assert board.loc["maddpg", "n"] == 10 and board.loc["maddpg", "success"] > board.loc["ddpg_single", "success"]
    md = (tables / "paper_budget_leaderboard.md").read_text()
    assert md.startswith("Best final success: MADDPG; not distinguishable from it: CD-MADDPG")
    assert reading.reading_section(tables, root).startswith("Best final success")


TINY = """extends = "paper_budget_search"
[train]
episodes = 12
eval_every = 2
eval_episodes = 2
checkpoint_every = 2
[env]
max_episode_steps = 12
[learner]
update = "reference"
"""


def _tiny_entrant(tmp_path: Path):
    from harness.run.enter import Entrant

    profile = tmp_path / "tiny.toml"
    profile.write_text(TINY)
    space = load_space(ROOT / "tests" / "outside_space.toml")
    return Entrant("outside_learner:hill_climber", space, str(profile), str(profile), trials=4, rungs=(4, 8, 12))


def _records(root: Path) -> dict:
    import json

    out = {}
    for path in sorted((root / "hill_climber").glob("trial_*")):
        if path.suffix == ".csv":
            out[path.name] = path.read_text()
        else:
            found = json.loads(path.read_text())
            out[path.name] = (found["params"], {r: v["score"] for r, v in found["rungs"].items()})
    return out


def test_enter_takes_an_outside_learner_through_search_kill_resume_selection_and_reading(tmp_path, monkeypatch):
    """Uninterrupted, then killed in the middle of a rung and resumed: the same records bit for bit, a trial pruned,
    the selection, and the selected configuration's reading seeds trained and read as a leaderboard row."""
    from harness.analysis.results import Arm, Results
    from harness.run import enter
    from harness.run.sweep import plan as sweep_plan
    from harness.run.sweep import run_sweep

    entrant = _tiny_entrant(tmp_path)
    whole = enter.search(entrant, tmp_path / "whole", tmp_path / "runs-whole", say=lambda _: None)
    real, calls = enter.run_group, []

    def killed_mid_rung(algo, seeds, config, dirs, report=None, on_evaluation=None, drop_diverged=False, until=None):
        calls.append(until)
        if until == 8 and len(calls) == 6:  # the second trial of rung 2: stopped at its checkpoint at 6, then killed
            real(algo, seeds, config, dirs, until=6)
            raise KeyboardInterrupt
        return real(algo, seeds, config, dirs, report, on_evaluation, drop_diverged, until)

    monkeypatch.setattr(enter, "run_group", killed_mid_rung)
    with pytest.raises(KeyboardInterrupt):
        enter.search(entrant, tmp_path / "killed", tmp_path / "runs-killed", say=lambda _: None)
    monkeypatch.setattr(enter, "run_group", real)
    resumed = enter.search(entrant, tmp_path / "killed", tmp_path / "runs-killed", say=lambda _: None)
    assert resumed == whole and _records(tmp_path / "killed") == _records(tmp_path / "whole")
    records = _records(tmp_path / "whole")
    reached = {name: max(map(int, value[1])) for name, value in records.items() if name.endswith(".json")}
    assert min(reached.values()) == 4 and max(reached.values()) == 12  # pruned at the first rung, one to the end
    assert enter.selection(entrant, tmp_path / "whole") == whole
    config = enter.reading_config(entrant, whole)
    trials = sweep_plan(config, [entrant.learner], [7, 8], tmp_path / "store")
    assert run_sweep(config, trials, jobs=1, show_progress=False).ok
    results = Results.join(tmp_path / "store", "tiny", {"hill_climber": Arm(config.profile, "hill_climber")})
    row = reading.leaderboard(results, tmp_path / "store", tmp_path / "whole", ("hill_climber",)).iloc[0]
    assert row["n"] == 2 and row["knobs"] == 2 and row["update"] == "own" and row["search_core_hours"] > 0
