"""The paper-budget protocol's reading (:mod:`harness.paper_budget`), on the reading engine: every entrant's reading
run joined once, the contrasts against DDPG-Single and CD-MADDPG and the paper's P1-P3 read by the pre-registered
rule, the group not distinguishable from the best, and the leaderboard (levels, episodes to 90% success, costs,
knobs, update path, CPU kinds). Also the protocol's generated pre-registration and its cost estimate.

Reads files only: the reading runs under ``results/runs/paper_budget-<entrant>/`` and the search records under
``results/paper_budget/``. Nothing is written until every entrant holds every reading seed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ... import paper_budget as plan
from ...cast import ENTRANTS, entrant_id, label
from ...costs import committed_references, per_trial_core_s, search_trial_equivalents, trial_cost_s
from ...cpukind import recorded_kind
from ...store import load_meta, read_json, write_csv, write_text
from .. import reading
from ..bench import segment_speedups
from ..comparisons import Comparison
from ..results import Arm, Results
from ..stats import bootstrap_ci, format_ci
from ..words import named_interval

ENTRANT_IDS = tuple(entrant_id(learner) for learner, _ in plan.ENTRANTS)


def _shown(entrant: str) -> str:
    """An entrant's label before any of its trials is read (an outside learner's own label comes with its trials)."""
    return {"td3_single": "TD3-Single"}.get(entrant, label(entrant))


def run_of(entrant: str) -> str:
    """The reading run of an entrant: ``paper_budget-<entrant>``."""
    return f"{plan.READING_PROFILE}-{entrant}"


def contrasts(entrants: tuple[str, ...] = ENTRANT_IDS) -> tuple[tuple[Comparison, str], ...]:
    """Every pre-registered contrast with its family: each other entrant minus each baseline on both measures, then
    P1-P3. Positive = the first-named better (higher success, closer)."""
    out = []
    families = dict(zip(plan.BASELINES, list(plan.FAMILIES)[:2]))
    for baseline in plan.BASELINES:
        for entrant in entrants:
            if entrant == baseline or baseline not in entrants:
                continue
            for source, metric, higher, _ in plan.MEASURES:
                out.append(
                    (
                        Comparison(f"{entrant}-{baseline}:{metric}", entrant, source, metric, higher, baseline, rule="none"),
                        families[baseline],
                    )
                )
    for pid, arm, against, source, metric, relative, paper in plan.PAPER_QUESTIONS:
        if {arm, against} <= set(entrants):
            higher = metric == "success"
            out.append((Comparison(pid, arm, source, metric, higher, against, relative, paper, rule="none"), "paper"))
    return tuple(out)


def reading_plan(entrants: tuple[str, ...] = ENTRANT_IDS) -> reading.Plan:
    """The pre-registered plan: one arm per entrant, its contrasts and families, the reading seeds."""
    chosen = contrasts(entrants)
    arms = {e: Arm(run_of(e), e) for e in entrants}
    return reading.Plan(
        plan.NAME, arms, tuple(c for c, _ in chosen), {c.id: f for c, f in chosen}, plan.READING_SEEDS, plan.ALPHA
    )


def episodes_to_success(evals: pd.DataFrame, budget: int = plan.EPISODES, level: float = plan.TO_SUCCESS) -> pd.DataFrame:
    """Per seed of one arm's evaluations: the first evaluation episode at which the mean success of the last 4
    evaluations (that one included) reaches ``level``, and whether it never did (``censored``: its value is then
    the budget)."""
    rows = []
    for seed, group in evals.sort_values(["seed", "episode"]).groupby("seed"):
        rolling = group["success_rate"].rolling(plan.SCORE_LAST_EVALUATIONS, min_periods=plan.SCORE_LAST_EVALUATIONS).mean()
        reached = group.loc[rolling >= level - 1e-12, "episode"]
        rows.append({"seed": int(seed), "episodes": int(reached.iloc[0]) if len(reached) else budget, "censored": reached.empty})
    return pd.DataFrame(rows, columns=["seed", "episodes", "censored"])


def censored_median(table: pd.DataFrame) -> float:
    """The median of episodes to the level over seeds, a censored seed above every observed one; infinity (shown
    "> budget") when half the seeds or more are censored."""
    n, censored = len(table), int(table["censored"].sum())
    if n == 0 or 2 * censored >= n:
        return math.inf
    return float(np.median(np.where(table["censored"], np.inf, table["episodes"])))


def best_group(results: Results, entrants: tuple[str, ...]) -> pd.DataFrame:
    """The entrant with the highest mean final success and each other's difference to it, with ``with_best``: the
    named interval of that difference contains 0 (see :data:`harness.paper_budget.BEST_GROUP`)."""
    source, metric, higher, _ = plan.MEASURES[0]
    means = {e: float(results.scores(e, source, metric).mean()) for e in entrants}
    best = max(entrants, key=lambda e: (means[e], -entrants.index(e)))
    against = tuple(Comparison(f"{e}-best", e, source, metric, higher, best, rule="none") for e in entrants if e != best)
    plan_ = reading.Plan(
        "best", {e: Arm(run_of(e), e) for e in entrants}, against, {c.id: None for c in against}, plan.READING_SEEDS
    )
    table = reading.read(plan_, results)
    table["with_best"] = [
        bool(low <= 0 <= high)
        for low, high in (named_interval(r.ci_low, r.ci_high, r.welch_low, r.welch_high) for r in table.itertuples())
    ]
    return table.assign(best=best)


def search_core_hours(search_root: Path, entrant: str) -> float:
    """What an entrant's search cost: per trial its core-seconds at the furthest rung it reached, summed."""
    total = 0.0
    for path in sorted((Path(search_root) / entrant).glob("trial_*.json")):
        found = read_json(path)
        rungs = found.get("rungs", {}) if isinstance(found, dict) else {}
        spent = [float(r["core_s"]) for r in rungs.values() if isinstance(r, dict) and isinstance(r.get("core_s"), (int, float))]
        total += max(spent, default=0.0)
    return total / 3600


def leaderboard(results: Results, runs_root: Path, search_root: Path, entrants: tuple[str, ...]) -> pd.DataFrame:
    """One row per entrant: n, diverged seeds, final success and converged distance with their bootstrap intervals,
    episodes to 90% success (median, censored seeds), search and reading core-hours, knobs, update path, CPU kinds."""
    rows = []
    for e in entrants:
        success = results.scores(e, "eval_last_4", "success")
        distance = results.scores(e, "train_last_10pct", "min_horizontal_distance_m")
        to_level = episodes_to_success(results.evals[results.evals["algo"] == e])
        meta = load_meta(runs_root, results.arms[e].run)
        meta = meta[(meta["algo"] == e) & meta["seed"].isin(plan.READING_SEEDS)]
        space = read_json(search_root / e / "space.json")  # None when it has none
        (success_low, success_high), (distance_low, distance_high) = bootstrap_ci(success), bootstrap_ci(distance)
        rows.append(
            {
                "entrant": e,
                "n": int(success.size),
                "diverged": int((meta["status"] == "diverged").sum()) if "status" in meta else 0,
                "success": float(success.mean()),
                "success_low": success_low,
                "success_high": success_high,
                "distance_m": float(distance.mean()),
                "distance_low_m": distance_low,
                "distance_high_m": distance_high,
                "episodes_to_90": censored_median(to_level),
                "censored_to_90": int(to_level["censored"].sum()),
                "search_core_hours": search_core_hours(search_root, e),
                "reading_core_hours": float(trial_cost_s(meta).sum() / 3600),
                "knobs": int(space["knobs"]) if isinstance(space, dict) and isinstance(space.get("knobs"), int) else None,
                "update": "own" if e not in ENTRANTS else results.config(e).learner.update,  # outside: its own
                "cpu_kinds": "; ".join(sorted({recorded_kind(m) for m in meta.to_dict("records")})),
            }
        )
    return pd.DataFrame(rows)


def leaderboard_markdown(board: pd.DataFrame, best: pd.DataFrame) -> str:
    """The leaderboard as Markdown, the best entrant and the group not distinguishable from it first."""
    group = {best["best"].iloc[0]} | set(best.loc[best["with_best"], "arm"]) if len(best) else set(board["entrant"])
    lines = [
        f"Best final success: {label(best['best'].iloc[0]) if len(best) else '-'}; not distinguishable from it: "
        + (", ".join(label(e) for e in board["entrant"] if e in group and e != best["best"].iloc[0]) or "none")
        + " (uncorrected; the best is chosen from the same data).",
        "",
        "| entrant | n | final success [95% CI] | converged distance [95% CI] | episodes to 90% | search core-h | "
        "reading core-h | knobs | update | CPU kinds |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in board.itertuples():
        to90 = f"> {plan.EPISODES:,}" if math.isinf(r.episodes_to_90) else f"{r.episodes_to_90:,.0f}"
        n = f"{r.n}" + (f" ({r.diverged} diverged)" if r.diverged else "")
        lines.append(
            f"| {label(r.entrant)} | {n} | {100 * r.success:.1f}% [{100 * r.success_low:.1f}, {100 * r.success_high:.1f}] | "
            f"{100 * r.distance_m:.2f} cm [{100 * r.distance_low_m:.2f}, {100 * r.distance_high_m:.2f}] | {to90} "
            f"({r.censored_to_90} censored) | {r.search_core_hours:.2f} | {r.reading_core_hours:.2f} | "
            f"{'' if r.knobs is None or (isinstance(r.knobs, float) and math.isnan(r.knobs)) else int(r.knobs)} | "
            f"{r.update} | {r.cpu_kinds} |"
        )
    return "\n".join(lines) + "\n"


def contrasts_markdown(table: pd.DataFrame) -> str:
    """Every contrast: estimate [bootstrap], Welch, exact permutation p, Holm within its family, the word, and the
    difference these seeds detect."""
    lines = [
        "| family | contrast | measure | estimate [bootstrap] | Welch | p | p (Holm) | word | detectable |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        scale, unit = (100, " points") if r.metric == "success" and not r.relative else (100, "%" if r.relative else " cm")
        name = r.id if r.family == "paper" else f"{label(r.arm)} - {label(r.against)}"
        measure = "success" if r.metric == "success" else "distance" + (" (relative)" if r.relative else "")
        lines.append(
            f"| {r.family} | {name} | {measure} | {format_ci(r.estimate, r.ci_low, r.ci_high, scale, '+.2g', unit)} | "
            f"[{r.welch_low * scale:+.2g}, {r.welch_high * scale:+.2g}] | {r.p_permutation:.2g} | {r.p_holm:.2g} | "
            f"{r.word} | {r.detectable_t * scale:.2g}{unit} |"
        )
    return "\n".join(lines) + "\n"


def power_line(table: pd.DataFrame) -> str:
    """The power first: the largest success difference these seeds need to detect (80%, t), over the pairs."""
    success = table[(table["metric"] == "success") & ~table["relative"].astype(bool)].dropna(subset=["detectable_t"])
    if success.empty:
        return ""
    worst = success.loc[success["detectable_t"].idxmax()]
    return (
        f"Power first: with {int(worst['n'])} seeds a side, a success difference below {100 * worst['detectable_t']:.0f} "
        f"points goes undetected with 80% power for the noisiest pair ({label(worst['arm'])} - {label(worst['against'])})."
    )


def curves_figure(results: Results, entrants: tuple[str, ...]):
    """Each entrant's evaluation success over training: the mean over seeds, a band of one standard deviation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ...cast import colour

    fig, ax = plt.subplots(figsize=(7, 4))
    for e in entrants:
        pivot = results.evals[results.evals["algo"] == e].pivot_table(index="seed", columns="episode", values="success_rate")
        mean, sd = pivot.mean().to_numpy(), pivot.std(ddof=1).fillna(0).to_numpy()
        x = pivot.columns.to_numpy()
        ax.plot(x, 100 * mean, color=colour(e), label=f"{label(e)} (n={len(pivot)})")
        ax.fill_between(x, 100 * np.clip(mean - sd, 0, 1), 100 * np.clip(mean + sd, 0, 1), color=colour(e), alpha=0.15)
    ax.axhline(100 * 0.96, color="black", lw=0.8, ls=":", label="the paper's CD-MADDPG (96%)")
    ax.set_xlabel("training episode")
    ax.set_ylabel("evaluation success (%), 50 targets")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("Tuned at the paper's budget: mean over the reading seeds, band 1 SD")
    fig.tight_layout()
    return fig


def write_reading(runs_root: Path, tables_dir: Path, figures_dir: Path | None, search_root: Path | None = None) -> list[Path]:
    """Once every entrant holds every reading seed: ``paper_budget_leaderboard``, ``paper_budget_contrasts`` (csv and
    md) and the curves figure; nothing before."""
    from ...store import RESULTS_DIR

    search_root = search_root or RESULTS_DIR / plan.NAME
    chosen = reading_plan()
    if not reading.complete(chosen, runs_root):
        return []
    results = reading.join(chosen, runs_root)
    table = reading.read(chosen, results)
    best = best_group(results, ENTRANT_IDS)
    board = leaderboard(results, runs_root, search_root, ENTRANT_IDS)
    paths = [
        tables_dir / f"{plan.NAME}_{name}" for name in ("leaderboard.csv", "leaderboard.md", "contrasts.csv", "contrasts.md")
    ]
    write_csv(paths[0], board)
    write_text(paths[1], leaderboard_markdown(board, best))
    write_csv(paths[2], pd.concat([table, best], ignore_index=True))
    write_text(paths[3], power_line(table) + "\n\n" + contrasts_markdown(table))
    if figures_dir is not None:
        from ...images import save_figure

        paths += save_figure(curves_figure(results, ENTRANT_IDS), figures_dir, f"{plan.NAME}_curves")
    return paths


COST_RUN = "paper"
COST_BENCH = "results/bench/update_paths/2026-12-22-vm.json"
STAND_IN = {"td3_single": "ddpg_single"}
"""The estimate's basis, fixed so it reads the same on every machine and later: each learner's committed `paper`
trials (its default at 20,000 episodes; every CPU kind's), over the compiled path's segment speed-up in the
committed benchmark; TD3-Single, which has no committed trial, at DDPG-Single's reference cost (one agent on the
global observation; its own update, not compiled)."""


def estimate_rows(root: Path, trials: int) -> pd.DataFrame:
    """Per entrant: the reference cost of a 20,000-episode seed, the speed-up of its update path, and the search's
    and reading's estimated core-hours at ``trials`` trials."""
    from ...store import config_hash

    runs = root / "results" / "runs"
    config = read_json(runs / COST_RUN / "ddpg" / "seed_0" / "meta.json")["config"]  # the run's one configuration
    refs = [r for r in committed_references(runs) if r.config_hash == config_hash(config)]
    by_name = {b["name"]: b for b in json.loads((root / COST_BENCH).read_text())["benchmarks"]}
    speedups = segment_speedups(by_name)
    rows = []
    for e in ENTRANT_IDS:
        learner = STAND_IN.get(e, e)
        cost_s, _ = per_trial_core_s(config, learner, refs, kind="(every kind)")
        speedup = 1.0 if e in STAND_IN else speedups[learner]
        seed_h = cost_s / 3600 / speedup
        rows.append(
            {
                "entrant": e,
                "reference_seed_core_hours": cost_s / 3600,
                "speedup": speedup,
                "search_core_hours": search_trial_equivalents(trials) * seed_h,
                "reading_core_hours": len(plan.READING_SEEDS) * seed_h,
            }
        )
    return pd.DataFrame(rows)


def estimated_total(root: Path, trials: int) -> float:
    rows = estimate_rows(root, trials)
    return float((rows["search_core_hours"] + rows["reading_core_hours"]).sum())


def _estimate_table(root: Path) -> list[str]:
    lines = [
        "| entrant | a 20,000-episode seed, reference path | update path's speed-up | search (9 trials) | "
        "search (6 trials) | reading (10 seeds) |",
        "|---|---|---|---|---|---|",
    ]
    design, cut = estimate_rows(root, plan.DESIGNED_TRIALS), estimate_rows(root, plan.CUT_TRIALS)
    for d, c in zip(design.itertuples(), cut.itertuples()):
        lines.append(
            f"| {_shown(d.entrant)} | {d.reference_seed_core_hours:.2f} core-h | "
            f"{d.speedup:.2f}x | {d.search_core_hours:.2f} | {c.search_core_hours:.2f} | {d.reading_core_hours:.2f} |"
        )
    total = lambda t: float((t["search_core_hours"] + t["reading_core_hours"]).sum())  # noqa: E731
    lines += ["", f"In all: {total(design):.1f} core-hours at 9 trials, {total(cut):.1f} at 6."]
    return lines


def preregistration_section(root: Path) -> str:
    """paper_repro.md's "paper_budget: pre-registration", generated from :mod:`harness.paper_budget` alone (and the
    committed costs its estimate reads): a test keeps the document equal to it."""
    entrants = []
    for learner, space in plan.ENTRANTS:
        from ...space import load_space

        n = len(load_space(root / space))
        entrants.append(f"{learner} (`{space}`, {n} knobs)")
    rungs = ", ".join(f"{r:,}" for r in plan.RUNGS)
    lines = [
        f"Committed in `harness/paper_budget.py` before the first of its trials (a test pins its SHA-256 and checks "
        f"the git history). The paper's question as the paper asks it: each method at its best *at the paper's budget* "
        f"({plan.EPISODES:,} episodes), then read on fresh seeds.",
        "",
        f"- **Entrants**: {'; '.join(entrants)}. An entrant is a learner and a search space; "
        f"`python -m harness enter LEARNER --space FILE` puts any through the same protocol.",
        f"- **Search**: {plan.TRIALS} trials per entrant (designed: {plan.DESIGNED_TRIALS}; cut by the cost rule "
        f"below), trial 0 the entrant's default, the others drawn independently from its space "
        f"(`numpy.random.default_rng([{plan.SAMPLER_SEED}, trial])`). Each trial trains tuning seeds "
        f"{', '.join(map(str, plan.TUNING_SEEDS))} as one stacked group on `{plan.SEARCH_PROFILE}` (evaluation targets "
        f"from seed {plan.SEARCH_EVAL_SEED}: 50 targets every {plan.EVAL_EVERY} episodes), the full {plan.EPISODES:,}-"
        f"episode configuration stopped at the rungs ({rungs} episodes; schedules are fractions of {plan.EPISODES:,} "
        f"episodes x 100 steps). Synchronous successive halving, eta {plan.ETA}: after each rung the best "
        f"{' then '.join(str(plan.keep(i)) for i in range(len(plan.RUNGS) - 1))} go on and the default always does, "
        "so the selection is compared with it at the reading budget; a rung's decision waits for all its trials.",
        f"- **Objective**: an evaluation scores success + {plan.SCORE_DISTANCE_WEIGHT} x clip(1 - distance / "
        f"{plan.SCORE_DISTANCE_SCALE_M} m, 0, 1); a trial's score at a rung is the mean of its last "
        f"{plan.SCORE_LAST_EVALUATIONS} evaluation scores up to the rung, per seed, then over the seeds. A diverged "
        "trial scores minus infinity.",
        "- **Selection**: of the trials at the last rung, the highest score at "
        f"{plan.EPISODES:,} episodes; a tie to the lower trial number (the default first).",
        f"- **Reading**: the selection on reading seeds {plan.READING_SEEDS[0]}-{plan.READING_SEEDS[-1]} and "
        f"evaluation targets from seed {plan.READING_EVAL_SEED} (`{plan.READING_PROFILE}`), stored as "
        f"`{plan.READING_PROFILE}-<entrant>`. Seeds and targets are disjoint from every earlier study's (a test). "
        f"Update path: `{plan.UPDATE}` for the cast (its learning comparison found no difference from the reference "
        "step's); an outside entrant runs its own update, and the leaderboard says which.",
        "- **Measures**: " + "; ".join(words for *_, words in plan.MEASURES) + "; and episodes to 90% success "
        "(the first evaluation at which the mean of the last 4 reaches 0.9, censored at the budget; a median with "
        'half the seeds censored or more reads "> 20,000"; reported, not contrasted).',
        "- **Contrasts and families**: "
        + "; ".join(f"*{name}*: {what}" for name, what in plan.FAMILIES.items())
        + ". Positive = the first-named better (higher success, closer). The test of each: the 95% percentile "
        "bootstrap over seeds, Welch's interval, the exact permutation p, Holm within the family, the difference 10 "
        "seeds a side detect with 80% power (t), stated first; the two-sided words (`harness/analysis/words.py`) on "
        "the wider of the bootstrap and Welch intervals, against the paper's value where it has one.",
        f"- **Ranks**: {plan.BEST_GROUP}",
        f"- **Divergence**: {plan.DIVERGENCE} {plan.CPU_KINDS}",
        f"- **Cost first**: budget {plan.BUDGET_CORE_HOURS:g} core-hours; the estimate below, from the committed "
        "`paper` trials (each learner's default at 20,000 episodes, every CPU kind) over the compiled path's measured "
        "speed-up (`results/bench/update_paths/`), TD3-Single at DDPG-Single's reference cost. At the design it is "
        f"over the budget, so the trial count is cut to {plan.CUT_TRIALS} for every entrant; nothing else is cut, "
        "and the run is reported against what it cost. The estimate counts a rung's episodes at the trial's average "
        "cost per episode (early episodes run longer: rung 1 is underestimated).",
        "",
        *_estimate_table(root),
    ]
    return "\n".join(lines) + "\n"


def reading_section(tables_dir: Path, runs_root: Path, search_root: Path | None = None) -> str:
    """The generated reading: the power line, the leaderboard and the contrasts once written; until then each
    entrant's progress (search selection and reading seeds in)."""
    board, contrasts_md = tables_dir / f"{plan.NAME}_leaderboard.md", tables_dir / f"{plan.NAME}_contrasts.md"
    if board.exists() and contrasts_md.exists():
        return board.read_text() + "\n" + contrasts_md.read_text()
    from ...store import RESULTS_DIR

    search_root = search_root or RESULTS_DIR / plan.NAME
    held = reading.seeds_in(reading_plan(), runs_root)
    lines = ["Pending: the reading is written once every entrant holds its 10 reading seeds.", ""]
    lines += ["| entrant | search trials recorded | reading seeds in |", "|---|---|---|"]
    for e in ENTRANT_IDS:
        recorded = len(list((Path(search_root) / e).glob("trial_*.json")))
        lines.append(f"| {_shown(e)} | {recorded} | {held[e]} of {len(plan.READING_SEEDS)} |")
    return "\n".join(lines) + "\n"
