"""What a user meets: overrides stored under their own name, an outside learner through every command, per-target
evaluations, live progress of a running trial, the export, replays and the README's animations."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from harness_helpers import TINY, tiny_config
from linear_model_learner import LinearModel

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = [a for s in TINY for a in ("--set", s)]


def _harness(*args, cwd=ROOT):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "tests")}  # where the outside learner lives
    return subprocess.run([sys.executable, "-m", "harness", *map(str, args)], cwd=cwd, capture_output=True, text=True, env=env)


def test_a_run_with_overrides_is_stored_under_its_own_name_and_never_mixes(tmp_path):
    from harness.config import load_run_config, named_run

    name = named_run(load_run_config("smoke", TINY), TINY).profile
    assert name.startswith("smoke-") and len(name) == len("smoke-") + 8
    first = _harness(
        "run", "--profile", "smoke", "--algos", "random", "--seeds", "0", "--no-progress", "--root", tmp_path, *SETTINGS
    )
    assert first.returncode == 0, first.stderr
    assert (tmp_path / name / "random" / "seed_0" / "manifest.json").exists() and not (tmp_path / "smoke").exists()
    other = named_run(load_run_config("smoke", [*TINY, "learner.gamma=0.9"]), TINY).profile
    assert other != name  # another config, another folder
    # a name given by hand that holds trials of another configuration is refused before anything trains
    clash = _harness(
        "run",
        "--profile",
        "smoke",
        "--name",
        name,
        "--algos",
        "random",
        "--seeds",
        "1",
        "--root",
        tmp_path,
        "--set",
        "train.episodes=7",
    )
    assert clash.returncode == 2 and "another configuration" in clash.stderr and "train.episodes" in clash.stderr
    assert "Traceback" not in clash.stderr and not (tmp_path / name / "random" / "seed_1").exists()


@pytest.fixture(scope="module")
def outside_store(tmp_path_factory):
    """An outside learner (tests/outside_learner.py, registered nowhere) and the random floor, trained by the CLI."""
    root = tmp_path_factory.mktemp("outside")
    run = _harness(
        "run", "--profile", "smoke", "--name", "byo", "--algos", "outside_learner:hill_climber,random", "--seeds", "0",
        "--jobs", "1", "--no-progress", "--root", root, *SETTINGS,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    return root


def test_an_outside_learner_trains_and_appears_in_the_tables_and_figures_under_its_own_name(outside_store, tmp_path):
    meta = json.loads((outside_store / "byo" / "hill_climber" / "seed_0" / "meta.json").read_text())
    assert meta["algo"] == "hill_climber" and meta["entry_point"] == "outside_learner:hill_climber"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "tests")}
    tables = subprocess.run(
        ["make", "-s", "tables", "PROFILE=byo", f"ROOT={outside_store}", "LEARNERS=outside_learner:hill_climber"],
        cwd=ROOT,
        env=env,
        capture_output=True,
    )
    assert tables.returncode == 0, tables.stderr  # as README says: verify, aggregate, tolerance, report into ROOT
    final = pd.read_csv(outside_store / "tables" / "byo_final.csv")
    assert {"hill_climber", "random"} <= set(final["algo"])
    assert _harness("figures", "--profile", "byo", "--root", outside_store).returncode == 0
    assert (outside_store / "figures" / "byo_fig5_success_rate.png").exists()
    assert "hill_climber" in set(pd.read_csv(outside_store / "tables" / "byo_tolerance.csv")["algo"])


def test_a_bad_outside_learner_is_one_line_of_error(tmp_path):
    for entry, says in (
        ("no_such_module:f", "cannot import no_such_module"),
        ("outside_learner:nothing", "has no nothing"),
        ("outside_learner:hill_climber.x", "package.module:factory"),
    ):
        result = _harness("run", "--profile", "smoke", "--algos", entry, "--root", tmp_path, "--dry-run")
        assert result.returncode == 2 and says in result.stderr and "Traceback" not in result.stderr, result.stderr


def test_every_row_carries_its_trial_and_evaluations_are_kept_per_target(outside_store):
    folder = outside_store / "byo" / "random" / "seed_0"
    for table in ("episodes", "evals", "eval_targets"):
        frame = pd.read_parquet(folder / f"{table}.parquet")
        assert list(frame.columns[:3]) == ["profile", "algo", "seed"]
        assert set(frame["profile"]) == {"byo"} and set(frame["algo"]) == {"random"} and set(frame["seed"]) == {0}
    evals, per_target = pd.read_parquet(folder / "evals.parquet"), pd.read_parquet(folder / "eval_targets.parquet")
    assert len(per_target) == len(evals) * 2  # the tiny profile's 2 targets
    means = per_target.groupby("episode")[["min_horizontal_distance_m", "final_angle_deg", "success"]].mean()
    assert np.array_equal(means["min_horizontal_distance_m"].to_numpy(), evals["min_horizontal_distance_m"].to_numpy())
    assert np.array_equal(means["success"].to_numpy(), evals["success_rate"].to_numpy())
    assert not any(folder.glob("*.live.parquet")) and not (folder / "progress.json").exists()


def test_export_writes_long_tables_finals_and_rliable_scores(outside_store, tmp_path):
    result = _harness("export", "--profile", "byo", "--root", outside_store, "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    episodes = pd.read_parquet(tmp_path / "byo_episodes.parquet")  # one call for the whole profile
    assert list(episodes.columns[:3]) == ["profile", "algo", "seed"] and len(episodes) == 2 * 6
    scores = np.load(tmp_path / "byo_scores.npz")
    evals = pd.read_parquet(outside_store / "byo" / "hill_climber" / "seed_0" / "evals.parquet")
    assert scores["hill_climber"].shape == (1, 1) and scores["hill_climber"][0, 0] == evals["success_rate"].iloc[-1]
    assert scores["hill_climber_per_target"].shape == (1, 2)
    finals = pd.read_csv(tmp_path / "byo_finals.csv")
    assert set(finals["source"]) == {"train_last_10pct", "final_eval", "eval_last_10pct"}
    committed = _harness("export", "--profile", "smoke", "--out", tmp_path / "smoke")  # trials without per-target rows
    assert committed.returncode == 0, committed.stderr
    smoke = np.load(tmp_path / "smoke" / "smoke_scores.npz")
    assert smoke["cd_maddpg"].shape == (3, 1) and not any(key.endswith("_per_target") for key in smoke)
    assert not (tmp_path / "smoke" / "smoke_eval_targets.parquet").exists()
    said = committed.stdout.splitlines()  # and it says what it left out, and why
    assert "left out smoke_eval_targets.parquet: no trial of the profile recorded eval_targets" in said
    assert "left out cd_maddpg_per_target: 0 of its 3 seeds recorded their evaluations per target" in committed.stdout
    assert "left out" not in result.stdout  # nothing left out of the outside learner's export
    empty = _harness("export", "--profile", "nothing_here", "--root", outside_store)
    assert empty.returncode == 2 and "no complete trials" in empty.stderr and "Traceback" not in empty.stderr


def test_a_replay_shows_exactly_the_final_evaluation(outside_store, tmp_path):
    from harness.run.replay import replay_frames

    folder = outside_store / "byo" / "hill_climber" / "seed_0"
    frames, rows = replay_frames(folder, targets=2, width=64, height=48, trusted=("outside_learner:hill_climber",))
    final = pd.read_parquet(folder / "eval_targets.parquet").query("episode == episode.max()").sort_values("target")
    for row, (_, stored) in zip(rows, final.iterrows(), strict=True):
        assert row["final_horizontal_distance_m"] == stored["final_horizontal_distance_m"]
        assert row["success"] == stored["success"] and row["length"] == stored["length"]
    assert len(frames) == final["length"].sum() + 2 * 5 and frames[0].shape == (48, 64, 3)
    refused = _harness("replay", folder, "--targets", "1", "--out", tmp_path / "r.gif")  # its code runs only when named
    assert refused.returncode == 2 and "--learner outside_learner:hill_climber" in refused.stderr
    gif = _harness("replay", folder, "--targets", "1", "--out", tmp_path / "r.gif", "--learner", "outside_learner:hill_climber")
    assert gif.returncode == 0 and "target 0:" in gif.stdout and (tmp_path / "r.gif").stat().st_size > 1000
    bad = _harness("replay", folder, "--out", tmp_path / "r.avi", "--learner", "outside_learner:hill_climber")
    assert bad.returncode == 2 and ".gif or .mp4" in bad.stderr


def test_a_running_trial_can_be_watched_from_its_files(tmp_path):
    from harness.analysis.live import running_trials
    from harness.run.group import run_trial

    seen = {}

    def look(episode: int) -> None:  # called after each episode, in the trial's process
        if episode == 5:  # after the checkpoint at episode 4
            seen["table"] = running_trials(tmp_path, "smoke")
            seen["live"] = pd.read_parquet(tmp_path / "smoke" / "ddpg" / "seed_0" / "episodes.live.parquet")

    run_trial("ddpg", 0, tiny_config("train.checkpoint_every=4"), tmp_path / "smoke" / "ddpg" / "seed_0", look)
    row = seen["table"].iloc[0]
    assert (row["algo"], row["seed"], row["episodes"], row["of"]) == ("ddpg", 0, 4, 6)
    assert 0 <= row["recent_success"] <= 1 and row["recent_min_distance_cm"] > 0 and row["eta_min"] >= 0
    assert list(seen["live"]["episode"]) == [1, 2, 3, 4] and set(seen["live"]["algo"]) == {"ddpg"}
    assert running_trials(tmp_path, "smoke").empty  # complete: nothing in progress, live files gone


def test_the_median_seed_is_chosen_by_rule():
    from harness.finals import median_seed

    finals = pd.DataFrame(
        {"algo": "a", "seed": [0, 1, 2, 3], "source": "final_eval", "metric": "success", "value": [0.9, 0.1, 0.5, 0.5]}
    )
    assert median_seed(finals, "a") == 2  # sorted 0.1 (1), 0.5 (2), 0.5 (3), 0.9 (0): the lower middle one
    assert median_seed(finals[finals.seed != 3], "a") == 2
    with pytest.raises(ValueError, match="no final_eval"):
        median_seed(finals, "b")


def test_the_readme_animations_are_those_of_the_committed_median_seeds():
    from harness.finals import median_seed

    table = pd.read_csv(ROOT / "results" / "tables" / "paper_animations.csv")
    final = pd.read_csv(ROOT / "results" / "tables" / "paper_final.csv")
    readme = (ROOT / "README.md").read_text()
    for algo, rows in table.groupby("algo"):
        assert (ROOT / rows["animation"].iloc[0]).stat().st_size > 10_000 and rows["animation"].iloc[0] in readme
        assert rows["seeds"].iloc[0] == final[(final.algo == algo) & (final.metric == "success")]["n"].iloc[0]
    from harness.finals import per_seed_final
    from harness.store import RUNS_DIR, load_tables

    finals = per_seed_final(load_tables(RUNS_DIR, "paper", "episodes"), load_tables(RUNS_DIR, "paper", "evals"))
    assert {algo: median_seed(finals, algo) for algo in table.algo.unique()} == dict(zip(table.algo, table.seed))


def test_convergence_figures_can_be_drawn_against_env_steps(tmp_path):
    import matplotlib.pyplot as plt

    from harness.analysis.figures import convergence_figure
    from harness.store import RUNS_DIR, load_tables

    episodes = load_tables(RUNS_DIR, "smoke", "episodes")
    fig, ax = convergence_figure(episodes, "success", "success rate", 1.0, "t", 10, x_axis="env_steps")
    line = next(line for line in ax.get_lines() if line.get_label().startswith("DDPG-Single"))
    x = line.get_xdata()
    ddpg_single = episodes[episodes.algo == "ddpg_single"]
    # the common grid runs from where every seed's first full window ends to where the shortest seed ends
    assert ax.get_xlabel() == "env steps" and x[-1] == ddpg_single.groupby("seed")["env_steps"].max().min()
    assert np.all(np.diff(x) > 0)
    plt.close(fig)
    result = _harness("figures", "--profile", "smoke", "--x", "env_steps", "--out", tmp_path)
    assert result.returncode == 0 and (tmp_path / "smoke_fig5_success_rate_env_steps.png").exists()


def test_the_readmes_first_screen_answers_then_says_how_to_start_then_defines_its_terms():
    import shlex

    from harness.__main__ import build_parser
    from harness.analysis.answer import MAX_DETAIL_WORDS, MAX_WORDS, answer_section, word_count

    text = (ROOT / "README.md").read_text()
    headings = ["## The answer", "## Quick start", "![success rate", "## Glossary", "## The paper"]
    places = [text.index(h) for h in headings]
    assert places == sorted(places) and places[-1] < text.index("## Two commands")
    answer = text.split("<!-- BEGIN generated:answer -->\n")[1].split("<!-- END generated:answer -->")[0]
    assert answer == answer_section(ROOT / "results" / "tables", ROOT / "results" / "runs")  # generated
    plain, figure, numbered = answer.strip().split("\n\n")
    assert word_count(plain) <= MAX_WORDS and "\n" not in plain  # the plain answer: one paragraph
    assert figure.startswith("![") and (ROOT / figure.split("](")[1].rstrip(")")).is_file()
    items = numbered.splitlines()
    assert [line[:3] for line in items] == [f"{i}. " for i in range(1, len(items) + 1)] and len(items) == 5
    assert all(word_count(line[3:]) <= MAX_DETAIL_WORDS for line in items)
    start = text[places[1] :].split("```\n")[1].splitlines()
    assert 1 <= len(start) <= 6 and all(line.startswith(("make ", ".venv/bin/python -m harness ")) for line in start)
    for line in start[1:]:  # each command is one the harness has, with arguments it accepts
        build_parser().parse_args(shlex.split(line.split("#")[0])[3:])
    glossary = text[places[3] : places[4]]
    for term in ("default", "tuned", "held-out", "detectable difference", "floor and ceiling", "profile", "stack"):
        assert f"- **{term}**:" in glossary, term


def _tracked_state() -> tuple[str, str]:
    """What git sees of the checkout: the diff of every tracked file against HEAD, and the untracked, unignored files."""
    git = ["git", "--no-optional-locks", "-C", str(ROOT)]
    diff = subprocess.run([*git, "diff", "HEAD", "--binary"], capture_output=True, check=True).stdout
    untracked = subprocess.run([*git, "ls-files", "--others", "--exclude-standard"], capture_output=True, check=True).stdout
    return diff.decode(errors="replace"), untracked.decode()


def test_make_reproduce_reuses_the_committed_trials_says_so_and_changes_no_committed_file():
    """On a clean clone `git status` stays clean; in a working copy, whatever was changed stays exactly as it was."""
    before = _tracked_state()
    command = ["make", "--no-print-directory", "reproduce", "PROFILE=smoke"]  # inside `make test` too
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert _tracked_state() == before
    assert "are the committed trials in" in done.stdout and "make reproduce ROOT=DIR" in done.stdout
    *_, machine, last = done.stdout.rstrip().splitlines()
    assert machine.startswith("What depends on this machine's CPU kind")
    assert last.startswith("profile smoke trains fewer episodes than the paper's 20,000: it does not test the paper's")
    assert "smoke: nothing left to train" in done.stdout.splitlines()[:3]  # the plan comes first
    assert "# CD-MADDPG against DDPG-Single" in done.stdout  # it ends with the headline table
    assert (ROOT / "build" / "reproduce" / "figures" / "smoke_fig5_success_rate.png").exists()


def test_make_reproduce_at_the_papers_budget_stops_before_training_with_its_estimate_and_the_command_to_go_on(tmp_path):
    """No 60-hour surprise: a plan over 2 core-hours prints its estimate from the committed costs and stops (exit 3)
    before any trial folder exists; ``--dry-run`` prints the same estimate and exits 0."""
    done = subprocess.run(["make", "reproduce", "PROFILE=paper", f"ROOT={tmp_path}"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode != 0 and not any(tmp_path.iterdir())
    plan = next(line for line in done.stdout.splitlines() if line.startswith("paper: 40 trial(s) left, 800,000 episodes"))
    hours = float(plan.split("estimated ")[1].split(" core-hours")[0])
    assert 10 < hours < 60  # the committed sweep took about 23 core-hours
    stop = done.stderr.splitlines()
    assert any(line.startswith("stopped before training: about ") and line.endswith("--yes (make: YES=1)") for line in stop)
    dry = _harness("run", "--profile", "paper", "--root", tmp_path, "--dry-run")
    assert dry.returncode == 0 and plan in dry.stdout and not any(tmp_path.iterdir())


def test_make_reproduce_checks_its_profile_before_anything_runs(tmp_path):
    done = subprocess.run(["make", "reproduce", "PROFILE=nope", f"ROOT={tmp_path}"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode != 0 and "nope" in done.stderr and not any(tmp_path.iterdir())


def test_a_learner_written_from_the_contract_trains_resumes_and_shows_beside_the_committed_smoke_trials(tmp_path):
    from harness_helpers import assert_resumes_bit_identically

    entry = "linear_model_learner:linear_model"
    assert_resumes_bit_identically(entry, tmp_path, max_episode_steps=30)

    mine = tmp_path / "mine"  # the README's three commands, the profile's own configuration
    run = _harness("run", "--profile", "smoke", "--algos", entry, "--seeds", "0", "--jobs", "1", "--no-progress", "--root", mine)
    assert run.returncode == 0, run.stderr
    assert json.loads((mine / "smoke" / "linear_model" / "seed_0" / "meta.json").read_text())["label"] == LinearModel.label
    for command in ("aggregate", "figures"):
        done = _harness(command, "--profile", "smoke", "--root", mine, "--beside", ROOT / "results" / "runs")
        assert done.returncode == 0, done.stderr
    final = pd.read_csv(mine / "tables" / "smoke_final.csv")
    assert set(final["algo"]) == {"linear_model", "cd_maddpg", "ddpg", "ddpg_single", "maddpg", "random"}
    assert "| Linear model (example) " in (mine / "tables" / "smoke_final.md").read_text()
    assert (mine / "figures" / "smoke_fig5_success_rate.png").exists() and not (
        ROOT / "results" / "runs" / "smoke" / "linear_model"
    ).exists()
    twice = _harness("aggregate", "--profile", "smoke", "--root", mine, "--beside", mine)
    assert twice.returncode == 2 and "a --root of your own" in twice.stderr


def test_the_ci_gate_runs_from_the_command_line_on_the_committed_smoke_trials():
    """`make check`'s last step, as CI runs it (a name shadowed inside the command dispatcher once broke it there)."""
    done = _harness("check", "--profile", "smoke")
    assert done.returncode == 0 and "check passed" in done.stdout, done.stderr[-2000:]
