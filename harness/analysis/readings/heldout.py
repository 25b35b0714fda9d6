"""The tuning study's held-out check read from the results store: each learner's selected and today's configuration
on the test seeds and targets selection never saw, the SB3 peers beside the selected DDPG-Single, what tuning bought
each learner (with intervals and the smallest difference the seeds detect) and what the runs cost. Pure statistics
over files: no torch, no simulator.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ... import protocol
from ...cast import PEERS, label
from ...costs import trial_cost_s
from ...store import completed_trials, is_complete, load_meta, run_name, write_csv
from .. import reading
from ..comparisons import Comparison
from ..results import Arm, Results
from ..stats import format_ci, summarize


def heldout_runs(runs_root: Path, algo: str, selected: int | None) -> dict[str, str]:
    """The held-out check's runs of one algorithm: 'today' (the test profile itself) and 'selected' (the run of the
    pre-registered selection, ``tune_test-<algo>-<selected>``), whichever has a complete trial of the algorithm (one
    still training is not yet part of the check). Another run whose name has that form (an ablation arm, an old
    selection) is never read in its place: a ValueError when it is there and the selected trial's is not."""
    root = Path(runs_root)

    def finished(run: str) -> bool:
        return any(is_complete(d) for d in (root / run / algo).glob("seed_*"))

    runs = {"today": protocol.TEST_PROFILE} if finished(protocol.TEST_PROFILE) else {}
    matching = sorted(p.name for p in root.glob(f"{protocol.TEST_PROFILE}-{algo}-[0-9][0-9][0-9]") if finished(p.name))
    chosen = None if selected is None else run_name(protocol.TEST_PROFILE, algo, selected)
    if chosen in matching:
        runs["selected"] = chosen
    elif matching:
        raise ValueError(
            f"{root}: held-out runs {', '.join(matching)} of {algo}, none of them the selected trial's "
            f"({chosen or 'no trial selected'}): rename or remove them"
        )
    return runs


def arm_name(algo: str, which: str, entrant: str) -> str:
    """The arm of one entrant of one learner's held-out run: ``<algo>/<which>/<entrant>`` (``which``: today or
    selected; the entrant is the learner itself, or a peer beside the selected DDPG-Single)."""
    return f"{algo}/{which}/{entrant}"


def heldout_results(runs_root: Path, selected: dict[str, int]) -> Results | None:
    """Every held-out run's entrants as one set of results, its arms named by :func:`arm_name` (``selected``: each
    learner's selected trial); None before any held-out run has a complete trial."""
    arms = {}
    for algo in protocol.ALGORITHMS:
        for which, run in heldout_runs(runs_root, algo, selected.get(algo)).items():
            present = {entrant for entrant, _, _ in completed_trials(runs_root, run)}
            entrants = [algo] + (list(PEERS) if algo == "ddpg_single" and which == "selected" else [])
            arms |= {arm_name(algo, which, e): Arm(run, e) for e in entrants if e in present}
    return reading.join_arms(runs_root, "held-out check", arms) if arms else None


def write_tables(runs_root: Path, tables_dir: Path, selected: dict[str, int]) -> list[Path]:
    """``tuning_heldout.csv`` (each entrant's held-out levels and cost) and ``tuning_gains.csv`` (what tuning bought)."""
    checked = heldout_results(runs_root, selected)
    frames = {
        "tuning_heldout": heldout_table(checked, heldout_core_hours(runs_root, selected)),
        "tuning_gains": gains_table(checked),
    }
    paths = []
    for name, frame in frames.items():
        paths.append(tables_dir / f"{name}.csv")
        write_csv(paths[-1], frame, exact=tuple(c for c in frame.columns if c in ("today", "selected")))
    return paths


def write_reading(runs_root: Path, tables_dir: Path) -> list[Path]:
    """The held-out check's tables from the committed selection (``tuning_selected.csv``) and the store."""
    from ...study import selected_trials

    return write_tables(runs_root, tables_dir, selected_trials(tables_dir))


def heldout_core_hours(runs_root: Path, selected: dict[str, int]) -> pd.DataFrame:
    """What each held-out entrant's seeds cost to train, per run (core-hours; a stacked group's time shared by its
    seeds), from the complete trials' meta.json."""
    rows = []
    runs = {run for algo in protocol.ALGORITHMS for run in heldout_runs(runs_root, algo, selected.get(algo)).values()}
    for run in sorted(runs):
        meta = load_meta(runs_root, run)
        for entrant, cost in meta.assign(cost_s=trial_cost_s(meta)).groupby("algo")["cost_s"].sum().items():
            rows.append({"run": run, "entrant": entrant, "core_hours": cost / 3600})
    return pd.DataFrame(rows, columns=["run", "entrant", "core_hours"])


HELDOUT_MEASURES = (("success", True), ("min_horizontal_distance_m", False))
"""The measures of the check, each with whether higher is better: final evaluation success and minimum distance."""
HELDOUT_COLUMNS = ["algo", "config", "run", "entrant", "metric", "n", "mean", "std", "iqm", "ci_low", "ci_high"]
GAIN_COLUMNS = [
    "algo", "entrant", "baseline", "metric", "n", "n_baseline", "estimate", "ci_low", "ci_high",
    "p_permutation", "welch_low", "welch_high", "detectable",
]  # fmt: skip


def heldout_table(results: Results | None, core_hours: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm and configuration (today's, the selected one; the peers beside the selected DDPG-Single): final
    evaluation success and minimum horizontal distance on the test seeds, with 95% bootstrap intervals over seeds,
    and what the entrant's seeds cost (``core_hours``: :func:`heldout_core_hours`)."""
    rows = [
        {"algo": algo, "config": which, "run": results.arms[name].run, "entrant": entrant, "metric": metric}
        | summarize(results.scores(name, "final_eval", metric))
        for name in ([] if results is None else results.arms)
        for algo, which, entrant in [name.split("/")]
        for metric, _ in HELDOUT_MEASURES
    ]
    return pd.DataFrame(rows, columns=HELDOUT_COLUMNS).merge(core_hours, on=["run", "entrant"], how="left")


PAPER_CONTRASTS = (("cd_maddpg", "ddpg_single"), ("cd_maddpg", "maddpg"))
"""The paper's two comparisons (its headline; curiosity on top of MADDPG), read here between selected configurations."""


def gain_comparisons() -> tuple[Comparison, ...]:
    """What tuning bought each learner (its selected configuration against today's), the selected DDPG-Single against
    each peer, and the paper's two comparisons between selected configurations, in both measures, as registry rows
    (positive = the first better; a pair whose runs are not in yet is left out by :func:`evaluate`)."""
    pairs = [(algo, "today", arm_name(algo, "today", algo)) for algo in protocol.ALGORITHMS]
    pairs += [("ddpg_single", peer, arm_name("ddpg_single", "selected", peer)) for peer in PEERS]
    pairs += [(algo, baseline, arm_name(baseline, "selected", baseline)) for algo, baseline in PAPER_CONTRASTS]
    return tuple(
        Comparison(
            f"gain:{algo}:{baseline}:{metric}",
            arm_name(algo, "selected", algo),
            "final_eval",
            metric,
            higher,
            against,
            rule="none",
        )
        for algo, baseline, against in pairs
        for metric, higher in HELDOUT_MEASURES
    )


def gains_table(results: Results | None) -> pd.DataFrame:
    """:func:`gain_comparisons` evaluated: the difference in means (positive = the first better: success in points,
    distance in metres closer), its 95% bootstrap interval (each side's seeds resampled), the two-sided permutation
    p-value, Welch's interval, and the true difference these seeds would flag at p < 0.05 with 80% power (t
    quantiles; "-" where a side has no spread)."""
    if results is None:
        return pd.DataFrame(columns=GAIN_COLUMNS)
    present = tuple(c for c in gain_comparisons() if {c.arm, c.against} <= set(results.arms))  # the pairs that are in
    plan = reading.Plan("held-out check", results.arms, present, {c.id: None for c in present}, protocol.TEST_SEEDS, words=False)
    table = reading.read(plan, results)
    parts = table["id"].str.split(":", expand=True)
    table = table.assign(algo=parts[1], entrant=parts[1], baseline=parts[2], n_baseline=table["n_against"])
    return table.assign(detectable=table["detectable_t"])[GAIN_COLUMNS]


def heldout_section(tables_dir: Path) -> str:
    """The held-out table: what tuning bought each learner on seeds and targets selection never saw, and the peers."""
    table = pd.read_csv(tables_dir / "tuning_heldout.csv")
    if table.empty:
        return (
            "No held-out run yet: today's configuration can run at any time, the selected one once its study has all "
            "its trials (`python -m harness heldout --algos ... --which today|selected`).\n"
        )
    lines = [
        f"Profile `{protocol.TEST_PROFILE}`: final evaluation on {protocol.TEST_TARGETS} targets, mean over the test seeds "
        "[95% bootstrap interval].",
        "",
        "| learner | configuration (run) | seeds | success | min horizontal distance (cm) | core-hours |",
        "|---|---|---|---|---|---|",
    ]
    for (algo, which, entrant), rows in table.groupby(["algo", "config", "entrant"], sort=False):
        by = rows.set_index("metric")
        success, distance = by.loc["success"], by.loc["min_horizontal_distance_m"]
        lines.append(
            f"| {label(entrant)} | {which} (`{success['run']}`) | {int(success['n'])} | "
            f"{format_ci(success['mean'], success['ci_low'], success['ci_high'], 100, '.0f', '%')} | "
            f"{format_ci(distance['mean'], distance['ci_low'], distance['ci_high'], 100, '.1f')} | "
            f"{success['core_hours']:.1f} |"
        )
    return "\n".join(lines) + "\n" + gains_lines(pd.read_csv(tables_dir / "tuning_gains.csv"))


def heldout_sentence(tables_dir: Path) -> str:
    """The held-out check in one sentence for the README's answer up front: per learner, final success on the test
    seeds under today's and the selected configuration (those it has run), the peers beside DDPG-Single and, once both
    have run, the paper's comparisons between selected configurations."""
    table = _table_or_empty(tables_dir / "tuning_heldout.csv", HELDOUT_COLUMNS)
    success = table[table["metric"] == "success"].set_index(["algo", "config", "entrant"])["mean"]
    parts = []
    for algo in protocol.ALGORITHMS:
        runs = [
            f"{which} {success[(algo, which, algo)]:.0%}" for which in ("today", "selected") if (algo, which, algo) in success
        ]
        if runs:
            parts.append(f"{label(algo)} " + ", ".join(runs))
    if not parts:
        return ""
    gains = _table_or_empty(tables_dir / "tuning_gains.csv", GAIN_COLUMNS)
    contrasts = [  # the paper's comparisons, once both selected configurations have run
        f"{label(row.algo)} minus {label(row.baseline)} {format_ci(row.estimate, row.ci_low, row.ci_high, 100, '+.0f')} "
        f"points (permutation p = {row.p_permutation:.2g}; {_beside_detectable(row.estimate, row.detectable)})"
        for row in gains[gains["metric"] == "success"].itertuples()
        if (row.algo, row.baseline) in PAPER_CONTRASTS
    ]
    peers = [
        f"{label(p)} {success[('ddpg_single', 'selected', p)]:.0%}" for p in PEERS if ("ddpg_single", "selected", p) in success
    ]
    complete = all((algo, which, algo) in success for algo in protocol.ALGORITHMS for which in ("today", "selected"))
    learners = table[(table["metric"] == "success") & (table["entrant"] == table["algo"])]["n"]
    low, high = int(learners.min()), int(learners.max())
    seeds = f"{low}" if low == high else f"{low} to {high}"
    return (
        f"Its held-out check{'' if complete else ' so far'} ({protocol.EPISODES:,} episodes, {seeds} test seeds and "
        f"{protocol.TEST_TARGETS} targets selection never saw; mean final success): "
        + "; ".join(parts)
        + (f"; beside the selected DDPG-Single, {' and '.join(peers)}" if peers else "")
        + "."
        + (
            " Between the selected configurations (not in the tuning protocol; pre-registered later as the ablations' C1 "
            "and C2), success: "
            f"{'; '.join(contrasts)}."
            if contrasts
            else ""
        )
    )


def _table_or_empty(path: Path, columns: list[str]) -> pd.DataFrame:
    """A committed table, or an empty one with its columns where none has been written yet."""
    return pd.read_csv(path) if path.exists() else pd.DataFrame(columns=columns)


GAINS_INTRO = (
    "What tuning bought each learner (selected against today), where the selected DDPG-Single stands against the "
    "peers and, once their checks have run, the paper's two comparisons between selected configurations (CD-MADDPG "
    "against DDPG-Single and against MADDPG, at the tuning budget, not the paper's; not in the tuning protocol, they "
    "were pre-registered later, read at 10 seeds, as the ablations' C1 and C2). Each: the difference of the means "
    "over the test seeds, positive = the first better (success in points; distance in cm closer) [95% bootstrap "
    "interval, each side's seeds resampled]; p, a two-sided permutation test of the difference (exact where the "
    "splits are few, uncorrected); Welch's t interval; and the true difference these seeds would flag at p < 0.05 "
    "with 80% power (t quantiles; - where a side has no spread)."
)


def gains_lines(gains: pd.DataFrame) -> str:
    """The gains table as Markdown: each difference with its interval, p-value and Welch interval beside the
    difference its seeds would flag."""
    if gains.empty:
        return ""
    lines = [
        "",
        GAINS_INTRO,
        "",
        "| learner | against | success (points) | p | Welch | detectable | distance (cm closer) | p | Welch | detectable |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (algo, baseline), rows in gains.groupby(["algo", "baseline"], sort=False):
        by = rows.set_index("metric")
        success, distance = by.loc["success"], by.loc["min_horizontal_distance_m"]
        if baseline == "today":
            against = f"{label(algo)} today"
        elif baseline in PEERS:
            against = f"{label(baseline)} ({int(success['n_baseline'])} seeds)"
        else:
            against = f"{label(baseline)} selected"
        lines.append(
            f"| {label(algo)} selected | {against} | {_gain_cells(success, '+.0f', '.0f')} | "
            f"{_gain_cells(distance, '+.1f', '.1f')} |"
        )
    return "\n".join(lines) + "\n" + peer_verdict(gains)


def _gain_cells(row: pd.Series, estimate: str, detectable: str) -> str:
    welch = f"[{100 * row['welch_low']:{estimate}}, {100 * row['welch_high']:{estimate}}]"
    flagged = "-" if pd.isna(row["detectable"]) else f"{100 * row['detectable']:{detectable}}"
    shown = format_ci(row["estimate"], row["ci_low"], row["ci_high"], 100, estimate)
    return f"{shown} | {row['p_permutation']:.2g} | {welch} | {flagged}"


def peer_verdict(gains: pd.DataFrame) -> str:
    """The bar our tuned DDPG-Single must meet, in one sentence: at least as good as the better SB3 peer (the higher
    held-out mean success), or by how much it falls short, beside the smallest difference the seeds detect."""
    rows = gains[(gains["algo"] == "ddpg_single") & gains["baseline"].isin(PEERS) & (gains["metric"] == "success")]
    if rows.empty:
        return ""
    closest = rows.loc[rows["estimate"].idxmin()]
    estimate = closest["estimate"]
    verdict = "is at least as good as" if estimate >= 0 else "falls short of"
    return (
        f"\nThe bar the tuning issue set (not the pre-registered protocol's): the better peer on the test seeds "
        f"({label(closest['baseline'])}, the higher mean success). The selected DDPG-Single {verdict} it on mean success: "
        f"{format_ci(estimate, closest['ci_low'], closest['ci_high'], 100, '+.0f')} points, a difference "
        f"{_beside_detectable(estimate, closest['detectable'])}.\n"
    )


def _beside_detectable(estimate: float, detectable: float) -> str:
    """A difference in success beside the true difference its seeds would flag, in words."""
    if pd.isna(detectable):
        return "one side has no spread"
    size = "larger" if abs(estimate) >= detectable else "smaller"
    return f"{size} than the {100 * detectable:.0f} points these seeds would flag with 80% power"
