"""The `paper_tuned` reading, by the rule :mod:`harness.paper_tuned` pre-registered: its four runs and `paper`'s
random floor joined into one set of results, and the primary questions P1-P3 evaluated as registry rows
(:mod:`.comparisons`) with Holm's correction, a direction and, where the paper gives a number, a magnitude verdict.

The reading is read only once every run has all its seeds (:func:`complete`): an interim table would invite reading
a verdict before its data are in.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import paper_tuned as plan
from ..cast import PAPER_ALGORITHMS, label
from ..finals import smoothing_window
from ..images import save_figure
from ..store import run_name, write_csv, write_text
from ..study import selected_trials
from .comparisons import NOT_THE_PAPERS_TASK, Comparison, evaluate, read_directions
from .figures import default_tuned_figure, draw_figures
from .results import Arm, Results, completed_seeds
from .stats import format_ci
from .tables import write_result_tables
from .verdict import preregistered_magnitude
from .words import NOT_TESTABLE


def arms(selected: dict[str, int]) -> dict[str, Arm]:
    """Each learner's `paper_tuned` run (``selected``: its selected trial) and the random floor of `paper`."""
    tuned = {algo: Arm(run_name(plan.NAME, algo, trial), algo) for algo, trial in selected.items()}
    return tuned | {plan.FLOOR[1]: Arm(*plan.FLOOR)}


def trials_in(runs_root: Path, selected: dict[str, int], seeds: tuple[int, ...] = plan.SEEDS) -> int:
    """How many of the pre-registered trials (four learners x ``seeds``) are complete; a diverged seed counts: it is
    written as it stood."""
    count = 0
    for arm in arms(selected).values():
        if arm.run != plan.FLOOR[0]:
            count += len(completed_seeds(runs_root, arm) & set(seeds))
    return count


def complete(runs_root: Path, selected: dict[str, int], seeds: tuple[int, ...] = plan.SEEDS) -> bool:
    """Whether every `paper_tuned` run holds all its pre-registered seeds."""
    return trials_in(runs_root, selected, seeds) == len(selected) * len(seeds)


def tuned_results(runs_root: Path, selected: dict[str, int], seeds: tuple[int, ...] = plan.SEEDS) -> Results:
    """The four tuned runs and `paper`'s random floor as one set of results named `paper_tuned`, on ``seeds``."""
    return Results.join(runs_root, plan.NAME, arms(selected)).of_seeds(seeds)


def primary_comparisons() -> tuple[Comparison, ...]:
    """P1-P3 as comparisons: ``better`` against ``baseline``, positive = ``better`` better; a magnitude verdict where
    the paper gives a number."""
    return tuple(
        Comparison(
            q.id,
            q.better,
            q.source,
            q.metric,
            higher_is_better=not q.lower_is_better,
            against=q.baseline,
            relative=q.relative,
            paper=q.paper_value,
            rule="interval" if q.paper_value is not None else "none",
            what=q.says,
        )
        for q in plan.QUESTIONS
    )


UNJUDGED = ("", NOT_TESTABLE, NOT_THE_PAPERS_TASK)
"""A row's verdict where no rule judges it: no paper value, no interval or too few seeds, another task."""
DEFAULT_SINGLE = "ddpg_single_default"
"""The arm of `paper`'s default DDPG-Single in the exploratory reading."""
EXPLORATORY_NAMES = {DEFAULT_SINGLE: "DDPG-Single (default)"}


def exploratory_comparisons() -> tuple[Comparison, ...]:
    """E1-E2, **not pre-registered** (chosen after the flips table showed DDPG-Single's tuned configuration doing worse
    at this budget than its default): P1 and P2 against the better of DDPG-Single's two measured configurations, its
    default, so that no verdict rests on a learner handicapped by its own selection."""
    return tuple(
        Comparison(
            q.id.replace("P", "E"),
            q.better,
            q.source,
            q.metric,
            higher_is_better=not q.lower_is_better,
            against=DEFAULT_SINGLE,
            relative=q.relative,
            paper=q.paper_value,
            rule="interval",
            what=f"{q.says}; DDPG-Single at its default configuration",
        )
        for q in plan.QUESTIONS
        if q.baseline == "ddpg_single"
    )


def exploratory_table(runs_root: Path, selected: dict[str, int], seeds: tuple[int, ...] = plan.SEEDS) -> pd.DataFrame:
    """E1-E2 evaluated as P1-P3 are (Holm over the two; Welch for the absolute difference only), on the tuned runs and
    `paper`'s default DDPG-Single, same seeds."""
    joined = Results.join(runs_root, plan.NAME, arms(selected) | {DEFAULT_SINGLE: Arm(plan.BASE_PROFILE, "ddpg_single")})
    comparisons = exploratory_comparisons()
    table = read_directions(evaluate(joined.of_seeds(seeds), comparisons), {c.id: "exploratory" for c in comparisons}, plan.ALPHA)
    table.loc[table["relative"], ["welch_low", "welch_high"]] = np.nan
    return table


def primary_table(results: Results) -> pd.DataFrame:
    """The evaluated P1-P3 with the pre-registered reading: ``p_holm`` (Holm over the three permutation p-values),
    ``direction`` (the estimate's sign where p_holm < ALPHA, else "no difference detected") and ``magnitude`` (the
    pre-registered one-sided rule against the paper's value, P1 and P2, :func:`.verdict.preregistered_magnitude`);
    beside them ``verdict``, the two-sided words (:mod:`.words`), which the pre-registration did not name. Welch's
    interval is kept for the absolute differences only."""
    table = read_directions(evaluate(results, primary_comparisons()), {q.id: "primary" for q in plan.QUESTIONS}, plan.ALPHA)
    table.loc[table["relative"], ["welch_low", "welch_high"]] = np.nan
    magnitude = [
        preregistered_magnitude(r.ci_low, r.ci_high, r.paper) if r.verdict not in UNJUDGED else r.verdict
        for r in table.itertuples()
    ]
    return table.assign(magnitude=magnitude)[
        [
            *table.columns[: table.columns.get_loc("verdict")],
            "magnitude",
            *table.columns[table.columns.get_loc("verdict") + 1 :],
            "verdict",
        ]
    ]


def flips_table(
    default_claims: pd.DataFrame, tuned_claims: pd.DataFrame, default_final: pd.DataFrame, tuned_final: pd.DataFrame
) -> pd.DataFrame:
    """Every claim's result and verdict under the default (`paper`) and the tuned reading side by side, ``flipped``
    where the verdict changed; then each learner's headline numbers (final evaluation success, converged distance)
    under both, from the two readings' claims and final tables."""
    claims = default_claims[["claim", "ours", "verdict"]].merge(
        tuned_claims[["claim", "ours", "verdict"]], on="claim", how="left", suffixes=("_default", "_tuned")
    )
    claims["flipped"] = claims["verdict_default"] != claims["verdict_tuned"]
    rows = []
    for algo in PAPER_ALGORITHMS:
        for (source, metric), (what, scale, unit) in HEADLINE_NUMBERS.items():
            shown = [_final(final, algo, source, metric, scale, unit) for final in (default_final, tuned_final)]
            rows.append({"claim": f"{label(algo)}: {what}", "ours_default": shown[0], "ours_tuned": shown[1]})
    learners = pd.DataFrame(rows).assign(verdict_default="", verdict_tuned="", flipped=False)
    return pd.concat([claims, learners], ignore_index=True)


HEADLINE_NUMBERS = {
    ("final_eval", "success"): ("final evaluation success", 100, "%"),
    ("train_last_10pct", "min_horizontal_distance_m"): ("converged minimum distance", 100, " cm"),
}
"""Each learner's numbers the flips table sets side by side: (source, metric) -> (words, display scale, unit)."""


def _final(final: pd.DataFrame, algo: str, source: str, metric: str, scale: float, unit: str) -> str:
    row = final[(final["algo"] == algo) & (final["source"] == source) & (final["metric"] == metric)]
    if row.empty:
        return "-"
    r = row.iloc[0]
    return f"{format_ci(r['mean'], r['ci_low'], r['ci_high'], scale, '.3g', unit)} (n={int(r['n'])})"


PRIMARY_NOTE = (
    'The pre-registered primary questions (paper_repro.md, "paper_tuned: pre-registration"), each CD-MADDPG against '
    "another learner on independent seeds, positive = CD-MADDPG better. Interval: 95% percentile bootstrap of the "
    "difference (P2: of the relative difference); Welch: Welch's t interval (absolute differences only); p: two-sided "
    "exact permutation test of the difference in means, Holm-adjusted over P1-P3; direction: the estimate's sign where "
    "the adjusted p < {alpha}, else no difference detected; magnitude: the pre-registered rule's word (reproduced "
    "if the whole bootstrap interval is at least the paper's value, not reproduced if wholly below it, else within "
    "CI), one-sided, so a difference far larger than the paper's reads reproduced; verdict: the two-sided words "
    'every other table uses, on the wider of the bootstrap and Welch intervals (paper_repro.md, "Verdict words"), added '
    "after the pre-registration and not part of it; detectable: the true difference these seeds would flag at "
    "p < 0.05 with 80% power (t quantiles)."
)
EXPLORATORY_NOTE = (
    "**Not pre-registered**: chosen after the default-against-tuned table above showed DDPG-Single's tuned "
    "configuration doing worse at this budget than its default. P1 and P2 again, with DDPG-Single at the better of "
    "its two measured configurations (its default `paper` run, same seeds), so that no reading rests on a learner "
    "handicapped by its "
    "own selection; the same tests, Holm over the two, read as exploratory, with the two-sided verdict words."
)
FLIPS_NOTE = (
    "Every claim under the default (`paper`, untuned) and the tuned (`paper_tuned`) configurations, same seeds, same "
    "rule; `flipped`: the verdict changed. Below the claims, each learner's headline numbers under both (mean [95% "
    "bootstrap interval], n seeds)."
)


def primary_markdown(table: pd.DataFrame, names: dict[str, str] | None = None) -> str:
    """P1-P3 (or E1-E2) in words and numbers, one row each; ``names``: how an arm outside the cast is shown. A table
    with the pre-registered rule's ``magnitude`` shows it in a column of its own, labelled, beside the two-sided
    ``verdict``."""
    show = lambda arm: (names or {}).get(arm, label(arm))  # noqa: E731
    registered = "magnitude" in table.columns
    rows = []
    for r in table.itertuples():
        scale, unit = (100, "%") if r.relative else (100, " points") if r.metric == "success" else (100, " cm")
        welch = "-" if not np.isfinite(r.welch_low) else f"[{r.welch_low * scale:+.3g}, {r.welch_high * scale:+.3g}]"
        paper_value = "-" if pd.isna(r.paper) else f"{r.paper * scale:+.3g}{unit}"
        words = f"{r.magnitude or '-'} | {r.verdict or '-'}" if registered else r.verdict or "-"
        rows.append(
            f"| {r.id} | {show(r.arm)} - {show(r.against)} | {format_ci(r.estimate, r.ci_low, r.ci_high, scale, '+.3g', unit)} "
            f"| {welch} | {r.n} / {r.n_against} | {r.p_permutation:.3g} | {r.p_holm:.3g} | {r.direction} | {paper_value} "
            f"| {words} | {r.detectable_t * scale:.3g}{unit} |"
        )
    verdicts = ["magnitude (pre-registered rule)", "verdict (two-sided words)"] if registered else ["verdict"]
    header = ["question", "contrast", "estimate [bootstrap]", "Welch", "n", "p", "p (Holm)", "direction", "paper", *verdicts]
    header.append("detectable")
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *rows])


def write_reading(runs_root: Path, tables_dir: Path, figures_dir: Path | None, seeds: tuple[int, ...] = plan.SEEDS) -> list[Path]:
    """Once every `paper_tuned` run holds ``seeds`` (nothing before: an interim table would invite an early reading):
    the `paper_tuned` tables and figures 5-9 (as for a profile), ``paper_tuned_primary`` (P1-P3),
    ``paper_tuned_exploratory`` (E1-E2, not pre-registered), ``paper_tuned_flips`` (against `paper`'s committed tables
    in ``tables_dir``) and (unless ``figures_dir`` is None: the tables alone, in seconds) the figure of each learner's
    default and tuned training success. Returns the paths written."""
    selected = selected_trials(tables_dir)
    if not complete(runs_root, selected, seeds):
        return []
    results = tuned_results(runs_root, selected, seeds)
    paths = write_result_tables(results, tables_dir)
    primary = primary_table(results)
    names = (plan.BASE_PROFILE, plan.NAME)
    claims, finals = ([pd.read_csv(tables_dir / f"{name}_{kind}.csv") for name in names] for kind in ("claims", "final"))
    flips = flips_table(*claims, *finals)
    shown = flips.assign(flipped=flips["flipped"].map({True: "**flipped**", False: ""}))
    for name, frame, title, text in (
        (
            "primary",
            primary,
            "paper_tuned: the primary questions P1-P3",
            PRIMARY_NOTE.format(alpha=plan.ALPHA) + "\n\n" + primary_markdown(primary),
        ),
        (
            "exploratory",
            exploratory := exploratory_table(runs_root, selected, seeds),
            "paper_tuned: P1 and P2 against the default DDPG-Single (exploratory)",
            EXPLORATORY_NOTE + "\n\n" + primary_markdown(exploratory, EXPLORATORY_NAMES),
        ),
        ("flips", flips, "Default against tuned: what changed", FLIPS_NOTE + "\n\n" + shown.to_markdown(index=False)),
    ):
        csv_path, md_path = tables_dir / f"{plan.NAME}_{name}.csv", tables_dir / f"{plan.NAME}_{name}.md"
        write_csv(csv_path, frame)
        write_text(md_path, f"# {title}\n\n{text}\n")
        paths += [csv_path, md_path]
    if figures_dir is None:
        return paths
    paths += draw_figures(results, figures_dir, tables_dir)
    default = Results.open(runs_root, plan.BASE_PROFILE).of_seeds(seeds)
    window = smoothing_window(results.budget)
    title = (
        "Training success, default (dotted) and tuned (solid): mean over seeds, 95% bootstrap band, "
        f"{window}-episode trailing mean"
    )
    figure = default_tuned_figure(
        default.episodes, results.episodes, "success", "training success (trailing mean)", window, title
    )
    return paths + save_figure(figure[0], figures_dir, f"{plan.NAME}_default_tuned")


READING_PENDING = (
    "Pending: {done} of {total} trials are in. The reading is written once all are: no interim table, which would "
    "invite an early reading.\n"
)
READING_FIGURES = (
    "Figures: training success of each learner under its default and its tuned configuration "
    "([`paper_tuned_default_tuned.png`](figures/paper_tuned_default_tuned.png)), and figures 5-9 of the tuned runs "
    "([`paper_tuned_fig5_success_rate.png`](figures/paper_tuned_fig5_success_rate.png), "
    "[`paper_tuned_fig5_evaluation_success.png`](figures/paper_tuned_fig5_evaluation_success.png), "
    "`figures/paper_tuned_fig6`-`fig9`); the claims table under the tuned configurations: "
    "`results/tables/paper_tuned_claims.md`.\n"
)


def reading_section(tables_dir: Path, runs_root: Path) -> str:
    """The generated section: P1-P3, the default-against-tuned table and E1-E2 once written, else how many trials are
    in."""
    primary, exploratory, flips = (tables_dir / f"{plan.NAME}_{name}.md" for name in ("primary", "exploratory", "flips"))
    if not primary.exists():
        selected = selected_trials(tables_dir)
        return READING_PENDING.format(done=trials_in(runs_root, selected), total=len(selected) * len(plan.SEEDS))
    return "\n".join((_untitled(primary), _untitled(flips), _untitled(exploratory), READING_FIGURES))


def _untitled(path: Path) -> str:
    """A written table's Markdown without its title line (the document's own heading stands above it)."""
    lines = path.read_text().splitlines()
    return "\n".join(lines[2:] if lines and lines[0].startswith("# ") else lines) + "\n"
