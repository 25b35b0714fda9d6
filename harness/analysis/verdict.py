"""The `paper_tuned` reading, by the rule :mod:`harness.paper_tuned` pre-registered: its generated text (the
pre-registration itself, with the power statement and the cost estimate it was written with), and the runs it
reads. Pure statistics over files: no torch, no simulator.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .. import paper_tuned as plan
from .. import protocol
from ..cast import label
from ..costs import trial_cost_s
from ..cpukind import recorded_kind
from ..finals import TAIL_FRACTION
from ..store import load_meta, load_tables, run_name
from ..study import selected_trials
from .results import Arm, Results, stored_config
from .stats import smallest_detectable

SESSION_H, MARGIN = 2.5, 1.3
"""A stacked group must finish inside one working session: K seeds x the per-seed estimate x 1.3 within 2.5 hours."""


def _heldout_results(runs_root: Path, tables_dir: Path) -> Results:
    """Each learner's selected configuration's held-out run, on the held-out seeds the power statement reads."""
    arms = {algo: Arm(run_name(protocol.TEST_PROFILE, algo, trial), algo) for algo, trial in selected_trials(tables_dir).items()}
    return Results.join(runs_root, f"{protocol.TEST_PROFILE} (selected)", arms).of_seeds(plan.POWER_SPREADS)


def power_table(runs_root: Path, tables_dir: Path) -> pd.DataFrame:
    """Per primary question, the true difference that len(SEEDS) seeds per side would flag (two-sided Welch test, 80%
    power) at p < 0.05 and at Holm's strictest step (0.05 / 3), from the held-out spreads of the selected
    configurations; for the relative P2, that difference over DDPG-Single's held-out mean."""
    results, n, rows = _heldout_results(runs_root, tables_dir), len(plan.SEEDS), []
    for q in plan.QUESTIONS:
        a, b = results.scores(q.better, q.source, q.metric), results.scores(q.baseline, q.source, q.metric)
        spreads = [(float(a.std(ddof=1)), n), (float(b.std(ddof=1)), n)]
        scale = 1 / b.mean() if q.relative else 1.0
        rows.append(
            {
                "question": q.id,
                "sd_better": spreads[0][0],
                "sd_baseline": spreads[1][0],
                "seeds_read": a.size,
                "detectable": scale * smallest_detectable(spreads, plan.ALPHA, plan.POWER),
                "detectable_holm": scale * smallest_detectable(spreads, plan.ALPHA / len(plan.QUESTIONS), plan.POWER),
            }
        )
    return pd.DataFrame(rows)


def paper_budget(runs_root: Path) -> tuple[int, int]:
    """`paper`'s episodes and step limit, as its committed trials ran."""
    config = stored_config(runs_root, plan.BASE_PROFILE)
    return config.train.episodes, config.env.max_episode_steps


def cost_table(runs_root: Path, tables_dir: Path) -> pd.DataFrame:
    """Per learner, the estimated core-hours of one `paper_tuned` seed: the held-out selected run's core-seconds per
    env step times the steps it would take at the paper's budget (its first 3,000 episodes as measured, the rest at
    the mean length of its last 10% of episodes), beside the upper bound (every episode at its step limit) and what a
    default `paper` seed cost; and the stacked group size K that fits a session."""
    rows = []
    paper_meta = load_meta(runs_root, plan.BASE_PROFILE)
    paper_meta = paper_meta.assign(cost_s=trial_cost_s(paper_meta))
    episodes_budget, step_limit = paper_budget(runs_root)
    for algo, trial in selected_trials(tables_dir).items():
        run = run_name(protocol.TEST_PROFILE, algo, trial)
        meta = load_meta(runs_root, run)
        meta = meta.assign(cost_s=trial_cost_s(meta))[meta.seed.isin(plan.POWER_SPREADS) & (meta.algo == algo)]
        episodes = load_tables(runs_root, run, "episodes")
        episodes = episodes[episodes.seed.isin(plan.POWER_SPREADS) & (episodes.algo == algo)]
        per_step = float((meta.cost_s / meta.env_steps).mean())
        late = episodes.groupby("seed")["length"].apply(lambda s: s.iloc[-max(1, int(round(TAIL_FRACTION * len(s)))) :].mean())
        steps = float(meta.env_steps.mean()) + (episodes_budget - protocol.EPISODES) * float(late.mean())
        estimate_h = per_step * steps / 3600
        default_h = float(paper_meta.loc[paper_meta.algo == algo, "cost_s"].median()) / 3600
        rows.append(
            {
                "algo": algo,
                "trial": trial,
                "core_hours_per_seed": estimate_h,
                "upper_bound_per_seed": per_step * episodes_budget * step_limit / 3600,
                "default_per_seed": default_h,
                "seeds": len(plan.SEEDS),
                "core_hours": estimate_h * len(plan.SEEDS),
                "group_size": max(1, math.floor(SESSION_H / (MARGIN * estimate_h))),
            }
        )
    return pd.DataFrame(rows)


def preregistered_magnitude(ci_low: float, ci_high: float, paper_value: float) -> str:
    """The magnitude rule as pre-registered (below, and :data:`PREREGISTRATION`), kept for the column it names:
    ``reproduced`` if the whole bootstrap interval is at least the paper's value, ``not reproduced`` if it lies wholly
    below, else ``within CI``. One-sided: a difference three times the paper's reads ``reproduced``; every other
    table reads the two-sided words of :mod:`.words` instead."""
    if ci_low >= paper_value:
        return "reproduced"
    return "not reproduced" if ci_high < paper_value else "within CI"


PREREGISTRATION = """\
Committed before the first `paper_tuned` trial ran, and generated from `harness/paper_tuned.py` (a test keeps the \
two equal). Terms: **default** is the untuned `paper` profile; **tuned** is the configuration the pre-registered \
tuning study selected at {tune_episodes:,} episodes (the tables' `today` and `selected`).

- **The runs**: four, one per learner, each `harness.run.tune.heldout_config(algo, profile="paper")`, stored as \
{runs}: `paper`'s budget ({episodes:,} episodes of at most {steps} steps), its seeds {seeds} and its evaluation \
targets, with the learner's selected knob values. The reader joins them and `paper`'s random floor into one set of \
tables and figures named `paper_tuned`. {schedules}
- **Three primary questions**, all unpaired (independent seeds per learner):
{questions}
- **Tests**: for each, the estimate, its {level:.0%} percentile bootstrap interval over seeds (each side's seeds \
resampled), a two-sided permutation test of the difference in means (exact over all splits of the {n} and {n} seeds; \
for P2 the difference in mean distance, whose sign is the relative change's), and Holm's correction over P1-P3. \
Welch's t interval beside the bootstrap for the absolute differences (P1, P3; not for the relative P2).
- **The verdict rule**: *direction*: where the Holm-adjusted p < {alpha} the sign of the estimate (CD-MADDPG better \
or worse), else "no difference detected"; *magnitude* (P1, P2): the claims table's rule against the paper's value \
(+19 points, +44%): reproduced if the whole bootstrap interval is at least the paper's value, not reproduced if it \
lies wholly below it, else within CI.
- **Power**, from the held-out spreads of the selected configurations ({power_seeds} seeds each, test seeds \
{power_first}-{power_last}, {tune_episodes:,} episodes), for {n} seeds per side: the true difference a two-sided Welch \
test flags with {power_fraction:.0%} power:
{power}
  At these spreads the paper's +19 points and +44% lie below what {n} seeds per side resolve: P1 and P2 can settle \
a direction only where the true difference is larger than the paper's or the spreads at {episodes:,} episodes are \
much smaller than at {tune_episodes:,}, and cannot settle the paper's magnitudes; a result below these sizes reads \
"no difference detected", never "no difference".
- **Divergence**: {divergence}
- **A tuned configuration worse than its default**: {worse}
- **Cost**, estimated before the runs from the held-out runs' core-seconds per env step (the first \
{tune_episodes:,} episodes as they ran, the remaining {rest:,} at the mean length of their last 10% of episodes); \
the upper bound has every episode at its step limit; a default `paper` seed's measured cost beside; K: the seeds per \
stacked group that fit a session ({session} h within {margin} x the estimate):

| learner | selected trial | core-hours per seed | upper bound | default `paper` seed | K | {n} seeds |
|---|---|---|---|---|---|---|
{costs}
| all four | | | | | | {total:.1f} |
"""


def preregistration_section(tables_dir: Path) -> str:
    """The pre-registration, generated from :mod:`harness.paper_tuned` with the power statement and the cost estimate
    computed from the committed held-out runs (its seeds fixed, so later seeds added to that check change nothing)."""
    runs_root = tables_dir.parent / "runs"
    trials, (episodes, steps) = selected_trials(tables_dir), paper_budget(runs_root)
    power, costs = power_table(runs_root, tables_dir), cost_table(runs_root, tables_dir)
    questions = []
    for q in plan.QUESTIONS:
        claim = "direction only: the paper gives no number" if q.paper_value is None else "direction and magnitude"
        questions.append(f"  - **{q.id}**: {q.says}; {claim}." + (f" {q.caveat}." if q.caveat else ""))
    unit = {"P1": " points", "P2": "% of DDPG-Single's held-out mean distance", "P3": " points"}
    power_lines = [
        f"  - {row.question}: {100 * row.detectable:.0f}{unit[row.question]} at p < {plan.ALPHA}, "
        f"{100 * row.detectable_holm:.0f} at Holm's strictest step (p < {plan.ALPHA / len(plan.QUESTIONS):.4f}) "
        f"(spreads {_spread(row, 'sd_better')} and {_spread(row, 'sd_baseline')})."
        for row in power.itertuples()
    ]
    cost_lines = [
        f"| {label(row.algo)} | {row.trial} | {row.core_hours_per_seed:.2f} | {row.upper_bound_per_seed:.2f} | "
        f"{row.default_per_seed:.2f} | {row.group_size} | {row.core_hours:.1f} |"
        for row in costs.itertuples()
    ]
    return PREREGISTRATION.format(
        tune_episodes=protocol.EPISODES,
        runs=", ".join(f"`{run_name(plan.NAME, a, t)}`" for a, t in trials.items()),
        episodes=episodes,
        steps=steps,
        seeds=f"{plan.SEEDS[0]}-{plan.SEEDS[-1]}",
        schedules=plan.SCHEDULES,
        questions="\n".join(questions),
        level=plan.LEVEL,
        n=len(plan.SEEDS),
        alpha=plan.ALPHA,
        power_seeds=len(plan.POWER_SPREADS),
        power_first=plan.POWER_SPREADS[0],
        power_last=plan.POWER_SPREADS[-1],
        power="\n".join(power_lines),
        power_fraction=plan.POWER,
        divergence=plan.DIVERGENCE,
        worse=plan.WORSE_THAN_DEFAULT,
        rest=episodes - protocol.EPISODES,
        session=SESSION_H,
        margin=MARGIN,
        costs="\n".join(cost_lines),
        total=float(costs.core_hours.sum()),
    )


def _spread(row, column: str) -> str:
    return f"{100 * getattr(row, column):.1f}" + (" cm" if row.question == "P2" else " points")


PROGRESS = """\
Trials in (each run's complete trials; a stacked group's time shared by its seeds), against the pre-registered \
estimate above; a seed's cost depends on the machine, so it is given per CPU kind (`harness/cpukind.py`):

| learner | run | seeds in | diverged | core-hours per seed, measured (median per CPU kind) | estimated | seeds left |
|---|---|---|---|---|---|---|
{rows}

{left}
"""
LEFT = (
    "Left: about {hours:.0f} core-hours on the {kind} that trained the latest trial: a run's measured cost per seed "
    "there where it has trials, else its estimate times the median ratio of measured to estimated cost there "
    "({ratio:.1f})."
)


def progress_section(tables_dir: Path, runs_root: Path) -> str:
    """How far the `paper_tuned` runs are, and what each seed cost (per CPU kind) against the pre-registered
    estimate."""
    estimate = cost_table(runs_root, tables_dir).set_index("algo")["core_hours_per_seed"]
    runs = {algo: run_name(plan.NAME, algo, trial) for algo, trial in selected_trials(tables_dir).items()}
    metas = {a: load_meta(runs_root, run) for a, run in runs.items() if any((runs_root / run).glob("*/seed_*/manifest.json"))}
    for meta in metas.values():
        meta["kind"] = [recorded_kind(row) for row in meta.to_dict("records")]
        meta["cost_h"] = trial_cost_s(meta) / 3600
    measured = {algo: meta.groupby("kind")["cost_h"].median().to_dict() for algo, meta in metas.items()}
    latest = max(((m["finished_at"].max(), m.loc[m["finished_at"].idxmax(), "kind"]) for m in metas.values()), default=None)
    kind = latest[1] if latest else None
    here = {algo: costs[kind] for algo, costs in measured.items() if kind in costs}
    ratio = float(np.median([here[a] / estimate[a] for a in here])) if here else 1.0
    rows, left_hours = [], 0.0
    for algo, run in runs.items():
        meta = metas.get(algo)
        done, diverged = (0, 0) if meta is None else (len(meta), int((meta["status"] == "diverged").sum()))
        left = len(plan.SEEDS) - done
        left_hours += left * here.get(algo, ratio * estimate[algo])
        cost = "; ".join(f"{v:.2f} ({k})" for k, v in sorted(measured.get(algo, {}).items())) or "-"
        rows.append(f"| {label(algo)} | `{run}` | {done} | {diverged} | {cost} | {estimate[algo]:.2f} | {left} |")
    return PROGRESS.format(rows="\n".join(rows), left=LEFT.format(hours=left_hours, kind=kind or "machine", ratio=ratio))
