"""Finals that one seed cannot swing, **not pre-registered**: every contrast of a pre-registered reading read again
under other final metrics and with one seed left out, so that a reader sees which verdicts depend on the choice of
final or rest on one seed.

For each contrast and each source of the final (:data:`SOURCES`: the last evaluation, as registered; the mean of
the last 4 evaluations; the training tail, which includes exploration and so is not comparable across noise
schedules): the estimate, its bootstrap and Welch intervals, the permutation p, Holm within the contrast's family,
the direction and the two-sided word (:mod:`.words`). Then leave-one-out: each (arm, seed) of the family dropped in
turn, Holm recomputed within the family, the largest change of the estimate (naming the seed) and every verdict
that changes (direction or word). A relative distance contrast is read also on log distance (a ratio of geometric
means), whose interval need not agree with the percentile bootstrap of the ratio of means.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..cast import label
from .comparisons import Comparison, evaluate, read_directions
from .results import Results
from .stats import difference_ci, format_ci, permutation_p_value, welch_interval
from .words import difference_word, named_interval

SOURCES = {
    "final_eval": "the last evaluation",
    "eval_last_4": "the mean of the last 4 evaluations",
    "train_last_10pct": "training over the last 10% of episodes (includes exploration)",
}
"""The finals each contrast is read on, and how each reads in words."""


@dataclasses.dataclass(frozen=True)
class Plan:
    """What one reading's robustness needs: its results, its contrasts, their Holm families (None: uncorrected),
    its level, and how an arm is shown."""

    name: str
    results: Results
    comparisons: tuple[Comparison, ...]
    families: Mapping[str, str | None]
    alpha: float
    names: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def show(self, arm: str) -> str:
        return self.names.get(arm, label(arm) if ":" not in arm else arm.split(":", 1)[1])


def _read(plan: Plan, evaluated: pd.DataFrame) -> pd.DataFrame:
    """Evaluated contrasts with Holm within their families, the direction, and the word on the named interval."""
    table = read_directions(evaluated, dict(plan.families), plan.alpha)
    table["word"] = [
        difference_word(
            *named_interval(r.ci_low, r.ci_high, *((np.nan, np.nan) if r.relative else (r.welch_low, r.welch_high))),
            r.paper if pd.notna(r.paper) else None,
        )
        for r in table.itertuples()
    ]
    return table.set_index("id")


def _read_without(plan: Plan, full: pd.DataFrame, comparisons: Sequence[Comparison], arm: str, index: int) -> pd.DataFrame:
    """The reading with one seed of ``arm`` left out: only the contrasts that name the arm are evaluated again, the
    others keep their rows, and Holm is recomputed within every family."""
    touched = [c for c in comparisons if arm in (c.arm, c.against)]
    again = evaluate(_WithoutOne(plan.results, arm, index), touched).set_index("id")
    columns = evaluate_columns(full)
    rows = pd.concat([full[columns].drop(index=again.index), again[columns]]).loc[full.index]
    return _read(plan, rows.reset_index())


def evaluate_columns(table: pd.DataFrame) -> list[str]:
    """The columns :func:`.comparisons.evaluate` writes (what a re-read replaces), of a read table."""
    from .comparisons import COLUMNS

    return [c for c in COLUMNS if c != "id" and c in table.columns]


@dataclasses.dataclass(frozen=True)
class _WithoutOne:
    """A reading's results with one arm's one seed left out, without copying its tables: each arm's per-seed values
    are the full results' with that seed's entry removed (values come in seed order, :meth:`Results.seeds`)."""

    base: Results
    arm: str
    index: int

    @property
    def arms(self) -> Mapping[str, object]:
        return self.base.arms

    def config(self, arm: str | None = None) -> object:
        return self.base.config(arm)

    def scores(self, arm: str, source: str, metric: str) -> np.ndarray:
        values = self.base.scores(arm, source, metric)
        return np.delete(values, self.index) if arm == self.arm else values


def _on_source(comparisons: Sequence[Comparison], source: str) -> tuple[Comparison, ...]:
    """The success contrasts read on ``source``; the others (distance) stay on the final they were registered on, so
    that the rows of the registered finals reproduce the registered reading, Holm included."""
    return tuple(dataclasses.replace(c, source=source) if c.metric == "success" else c for c in comparisons)


def _flips(plan: Plan, full: pd.Series, touched: Mapping[tuple[str, int], pd.Series]) -> str:
    """Every verdict (direction, word) that leaving one seed out changes, grouped by change and arm, naming the
    seeds: ``direction worse -> no difference detected without CD-MADDPG seed 2008 or 2001, MADDPG seed 2003``."""
    changed: dict[tuple[str, str, str], dict[str, list[str]]] = {}
    for (arm, seed), row in touched.items():
        for what in ("direction", "word"):
            if row[what] != full[what]:
                changed.setdefault((what, full[what], row[what]), {}).setdefault(plan.show(arm), []).append(str(seed))
    return "; ".join(
        f"{what} {old} -> {new} without " + ", ".join(f"{arm} seed {' or '.join(seeds)}" for arm, seeds in arms.items())
        for (what, old, new), arms in changed.items()
    )


def robustness_table(plan: Plan) -> pd.DataFrame:
    """One row per (contrast, source): the reading on that source, and its leave-one-out summary."""
    rows = []
    arms = sorted({arm for c in plan.comparisons for arm in (c.arm, c.against)})
    for source in SOURCES:
        comparisons = _on_source(plan.comparisons, source)
        full = _read(plan, evaluate(plan.results, comparisons))
        dropped = {
            (arm, seed): _read_without(plan, full, comparisons, arm, i)
            for arm in arms
            for i, seed in enumerate(plan.results.seeds(arm))
        }
        for c, registered in zip(comparisons, plan.comparisons):
            if c.metric != "success" and source != next(iter(SOURCES)):
                continue  # a distance contrast is read on its registered final once
            r = full.loc[c.id]
            touched = {drop: table.loc[c.id] for drop, table in dropped.items() if c.id in table.index}
            changes = {drop: abs(t["estimate"] - r["estimate"]) for drop, t in touched.items()}
            worst = max(changes, key=changes.get) if changes else None
            rows.append(
                {
                    "reading": plan.name,
                    "id": c.id,
                    "arm": c.arm,
                    "against": c.against,
                    "metric": c.metric,
                    "relative": c.relative,
                    "source": c.source,
                    "registered": c.source == registered.source,
                    "final": SOURCES[c.source],
                    **{k: r[k] for k in ("n", "n_against", "estimate", "ci_low", "ci_high")},
                    "welch_low": np.nan if c.relative else r["welch_low"],  # Welch's interval is of absolute differences
                    "welch_high": np.nan if c.relative else r["welch_high"],
                    **{k: r[k] for k in ("p_permutation", "p_holm", "direction", "word", "paper")},
                    "loo_largest_change": changes[worst] if worst else np.nan,
                    "loo_largest_change_without": f"{plan.show(worst[0])} seed {worst[1]}" if worst else "",
                    "loo_flips": _flips(plan, r, touched),
                }
            )
    return pd.DataFrame(rows)


def log_distance_row(plan: Plan, comparison: Comparison) -> dict:
    """A relative distance contrast on log distance: 1 - exp(mean log d_arm - mean log d_against), the improvement of
    the geometric mean (positive = ``arm`` closer), with the bootstrap and Welch intervals and the permutation p of
    the difference of mean logs."""
    a = np.log(plan.results.scores(comparison.arm, comparison.source, comparison.metric))
    b = np.log(plan.results.scores(comparison.against, comparison.source, comparison.metric))
    to_ratio = lambda d: 1 - np.exp(-d)  # noqa: E731  (d: mean log b - mean log a, positive = a closer)
    diff = difference_ci(b, a, relative=False)
    welch = welch_interval(b, a)
    low, high = named_interval(to_ratio(diff["ci_low"]), to_ratio(diff["ci_high"]), to_ratio(welch[0]), to_ratio(welch[1]))
    return {
        "reading": plan.name,
        "id": f"{comparison.id} (log distance)",
        "estimate": float(to_ratio(diff["estimate"])),
        "ci_low": float(to_ratio(diff["ci_low"])),
        "ci_high": float(to_ratio(diff["ci_high"])),
        "welch_low": float(to_ratio(welch[0])),
        "welch_high": float(to_ratio(welch[1])),
        "p_permutation": permutation_p_value(a, b),
        "word": difference_word(low, high, comparison.paper),
        "paper": comparison.paper,
    }


BOUND_IDS = ("A1", "A2", "A3")
"""The curiosity contrasts made in a MADDPG-family configuration: the bound on a curiosity gain reads their Welch
upper bounds (curiosity's side first in each)."""


def curiosity_bound_row(plan: Plan) -> dict:
    """The largest curiosity gain the MADDPG-family ablations leave open (the highest Welch upper bound of
    :data:`BOUND_IDS`, success at the registered final) and the same with each (arm, seed) left out in turn: its
    largest value and the seed whose removal gives it."""
    chosen = [c for c in plan.comparisons if c.id in BOUND_IDS]

    def bound(results: object) -> float:
        return max(
            welch_interval(results.scores(c.arm, c.source, c.metric), results.scores(c.against, c.source, c.metric))[1]
            for c in chosen
        )

    full = bound(plan.results)
    arms = sorted({arm for c in chosen for arm in (c.arm, c.against)})
    dropped = {
        (arm, seed): bound(_WithoutOne(plan.results, arm, i)) for arm in arms for i, seed in enumerate(plan.results.seeds(arm))
    }
    worst = max(dropped, key=dropped.get)
    return {
        "reading": plan.name,
        "id": f"bound:{BOUND_IDS[0]}-{BOUND_IDS[-1]}",
        "source": "final_eval",
        "estimate": full,
        "loo_largest_change": dropped[worst] - full,
        "loo_largest_change_without": f"{plan.show(worst[0])} seed {worst[1]}",
    }


NOTE = (
    "**Not pre-registered**: the reading's contrasts read again on other finals and with one seed left out, so that "
    "a verdict that depends on the choice of final or rests on one seed shows. Rows marked * are the final as "
    "registered. p (Holm): within the contrast's family on that final; word: the two-sided words on the wider of the "
    "bootstrap and Welch intervals; leave-one-out: each (arm, seed) dropped in turn, Holm recomputed; the largest "
    "change of the estimate and the seed that makes it, and every verdict that changes."
)
HEADER = (
    "| contrast | final | estimate [bootstrap] | Welch | p | p (Holm) | direction | word | leave-one-out: largest change "
    "| verdicts one seed changes |\n|---|---|---|---|---|---|---|---|---|---|"
)


def markdown(plan: Plan, table: pd.DataFrame, extra: Sequence[dict] = ()) -> str:
    """The table as Markdown under its note; ``extra``: rows on another scale (log distance), shown after."""
    lines = [NOTE, "", HEADER]
    order = {c.id: i for i, c in enumerate(plan.comparisons)}
    table = table.assign(_order=table["id"].map(order)).sort_values(["_order"], kind="stable")
    for r in table.itertuples():
        unit, scale = ("%" if r.relative else " points" if r.metric == "success" else " cm"), 100
        welch = "-" if not np.isfinite(r.welch_low) else f"[{r.welch_low * scale:+.2g}, {r.welch_high * scale:+.2g}]"
        contrast = f"{r.id} {plan.show(r.arm)} - {plan.show(r.against)}"
        mark = " *" if r.registered else ""
        change = (
            "-"
            if not np.isfinite(r.loo_largest_change)
            else f"{r.loo_largest_change * scale:.2g}{unit} ({r.loo_largest_change_without})"
        )
        lines.append(
            f"| {contrast}{mark} | {r.final} | {format_ci(r.estimate, r.ci_low, r.ci_high, scale, '+.2g', unit)} | {welch} | "
            f"{r.p_permutation:.2g} | {r.p_holm:.2g} | {r.direction} | {r.word} | {change} | {r.loo_flips or 'none'} |"
        )
    for r in extra:
        shown = format_ci(r["estimate"], r["ci_low"], r["ci_high"], 100, "+.2g", "%")
        welch = f"[{100 * r['welch_low']:+.2g}, {100 * r['welch_high']:+.2g}]"
        cells = (
            r["id"],
            "training tail, geometric means",
            shown,
            welch,
            f"{r['p_permutation']:.2g}",
            "-",
            "-",
            r["word"],
            "-",
            "-",
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


BOUND_TEXT = (
    "\nThe largest curiosity gain the MADDPG-family ablations ({shown}) leave open: the highest of their Welch upper "
    "bounds, {points:.1f} points; with one seed left out, at most {points_loo:.1f} (without {loo_largest_change_without}).\n"
)


def plans(runs_root: Path, tables_dir: Path) -> list[Plan]:
    """The three readings' plans, from the committed selection: `paper_tuned` (P1-P3 and the exploratory E1-E2), the
    ablations at the tuning budget (A1-A4, S1-S3, C1-C2), the held-out check (its gains, read uncorrected)."""
    from .. import paper_tuned, tuned_ablations
    from ..study import selected_trials
    from . import tuned_reading
    from .readings import ablations as ablation_reading
    from .readings import heldout
    from .results import Arm

    selected = selected_trials(tables_dir)
    single_default = {tuned_reading.DEFAULT_SINGLE: Arm(paper_tuned.BASE_PROFILE, "ddpg_single")}
    tuned = Results.join(runs_root, paper_tuned.NAME, tuned_reading.arms(selected) | single_default).of_seeds(paper_tuned.SEEDS)
    primary, exploratory = tuned_reading.primary_comparisons(), tuned_reading.exploratory_comparisons()
    families = {c.id: "primary" for c in primary} | {c.id: "exploratory" for c in exploratory}
    ablation_arms = ablation_reading.expected_arms(selected)
    ablations = Results.join(runs_root, "tuned_ablations", ablation_arms).of_seeds(tuned_ablations.SEEDS)
    held = heldout.heldout_results(runs_root, selected)
    names = {arm: f"{label(a)} {which}" if a == e else label(e) for arm in held.arms for a, which, e in [arm.split("/")]}
    gains = heldout.gain_comparisons()
    return [
        Plan(paper_tuned.NAME, tuned, primary + exploratory, families, paper_tuned.ALPHA, tuned_reading.EXPLORATORY_NAMES),
        Plan("tuned_ablations", ablations, ablation_reading.contrasts(), ablation_reading.FAMILIES, tuned_ablations.ALPHA),
        Plan(
            "tuning_heldout",
            held,
            tuple(c for c in gains if c.id in set(evaluate(held, gains)["id"])),
            dict.fromkeys((c.id for c in gains), None),
            0.05,
            names,
        ),
    ]


def write_robustness(runs_root: Path, tables_dir: Path) -> list[Path]:
    """``<reading>_robustness.csv`` and ``.md`` for each reading of :func:`plans` (the log-distance rows of its
    relative distance contrasts in the csv too, with ``source`` ``log``)."""
    from ..store import write_csv, write_text

    paths = []
    for plan in plans(runs_root, tables_dir):
        table = robustness_table(plan)
        extra = [
            log_distance_row(plan, c) | {"source": "log"}
            for c in plan.comparisons
            if c.relative and c.metric.endswith("distance_m")
        ]
        bound = [curiosity_bound_row(plan)] if set(BOUND_IDS) <= {c.id for c in plan.comparisons} else []
        frame = pd.concat([table, pd.DataFrame(extra + bound)], ignore_index=True)
        csv_path, md_path = tables_dir / f"{plan.name}_robustness.csv", tables_dir / f"{plan.name}_robustness.md"
        write_csv(csv_path, frame)
        text = markdown(plan, table, extra) + "".join(
            BOUND_TEXT.format(
                **row,
                shown=row["id"].removeprefix("bound:"),
                points=100 * row["estimate"],
                points_loo=100 * (row["estimate"] + row["loo_largest_change"]),
            )
            for row in bound
        )
        write_text(md_path, f"# {plan.name}: robustness of its verdicts (not pre-registered)\n\n{text}")
        paths += [csv_path, md_path]
    return paths


READINGS = ("paper_tuned", "tuned_ablations", "tuning_heldout")
"""The readings whose verdicts are read for robustness, by the prefix of their tables."""


@dataclasses.dataclass(frozen=True)
class Fragility:
    """How one registered contrast's verdict holds up: the finals on which its verdict differs (with the verdict
    there), and the verdict changes leaving one seed out makes."""

    reading: str
    id: str
    registered: str
    other_finals: tuple[tuple[str, str, str], ...]
    """(final, direction, word) where they differ from the registered final's."""
    one_seed: str

    @property
    def depends_on_the_final(self) -> bool:
        return bool(self.other_finals)

    @property
    def rests_on_one_seed(self) -> bool:
        return bool(self.one_seed)


def fragilities(tables_dir: Path) -> dict[tuple[str, str], Fragility]:
    """Every registered contrast of the committed robustness tables that depends on the final or rests on one seed."""
    found = {}
    for reading in READINGS:
        path = tables_dir / f"{reading}_robustness.csv"
        if not path.exists():
            continue
        table = pd.read_csv(path, keep_default_na=False, na_values=[""])
        table = table[table["source"] != "log"]
        table = table[~table["id"].str.startswith("bound:")]
        for contrast, rows in table.groupby("id", sort=False):
            registered = rows[rows["registered"].astype(str) == "True"].iloc[0]
            others = tuple(
                (r["final"], r["direction"], r["word"])
                for _, r in rows.iterrows()
                if (r["direction"], r["word"]) != (registered["direction"], registered["word"])
            )
            one_seed = registered["loo_flips"] if isinstance(registered["loo_flips"], str) else ""
            if others or one_seed:
                verdict = f"{registered['direction']} / {registered['word']}"
                found[(reading, contrast)] = Fragility(reading, contrast, verdict, others, one_seed)
    return found


def fragility_section(tables_dir: Path) -> str:
    """paper_repro.md's list of the registered verdicts that depend on the final or rest on one seed."""
    lines = []
    for f in fragilities(tables_dir).values():
        said = []
        if f.depends_on_the_final:
            said.append("depends on the final (" + "; ".join(f"{final}: {d} / {w}" for final, d, w in f.other_finals) + ")")
        if f.rests_on_one_seed:
            said.append(f"rests on one seed ({f.one_seed})")
        lines.append(f"- `{f.reading}` {f.id}, registered {f.registered}: " + "; ".join(said) + ".")
    return "\n".join(lines or ["- none."]) + "\n"
