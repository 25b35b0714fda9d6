"""The tuning study's held-out check read from the results store: each learner's selected and today's configuration
on the test seeds and targets selection never saw, the SB3 peers beside the selected DDPG-Single, what tuning bought
each learner (with intervals and the smallest difference the seeds detect) and what the runs cost. Pure statistics
over files: no torch, no simulator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import protocol
from ..cast import PEERS, label
from ..store import is_complete, load_meta, run_name
from .costs import trial_cost_s
from .results import Results
from .stats import detectable_difference, difference_ci, format_ci, summarize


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


HeldoutKey = tuple[str, str, str, str]  # algo, config ('today' / 'selected'), run, entrant


def heldout_values(runs_root: Path, selected: dict[str, int]) -> dict[HeldoutKey, dict[str, np.ndarray]]:
    """Per algorithm, configuration and entrant (the peers beside the selected DDPG-Single): each test seed's final
    evaluation success and minimum horizontal distance, read from the held-out runs' files (``selected``: each
    algorithm's selected trial)."""
    values: dict[HeldoutKey, dict[str, np.ndarray]] = {}
    opened: dict[str, Results] = {}  # per run, read once: today's run holds every learner's seeds
    for algo in protocol.ALGORITHMS:
        for which, run in heldout_runs(runs_root, algo, selected.get(algo)).items():
            entrants = [algo] + (list(PEERS) if algo == "ddpg_single" and which == "selected" else [])
            if run not in opened:
                opened[run] = Results.open(runs_root, run)
            for entrant in entrants:
                metrics = {metric: opened[run].scores(entrant, "final_eval", metric) for metric in HELDOUT_METRICS}
                if all(v.size for v in metrics.values()):
                    values[(algo, which, run, entrant)] = metrics
    return values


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


HELDOUT_METRICS = ("success", "min_horizontal_distance_m")
HELDOUT_COLUMNS = ["algo", "config", "run", "entrant", "metric", "n", "mean", "std", "iqm", "ci_low", "ci_high"]
GAIN_COLUMNS = ["algo", "entrant", "baseline", "metric", "n", "n_baseline", "estimate", "ci_low", "ci_high", "detectable"]


def heldout_table(values: dict[HeldoutKey, dict[str, np.ndarray]], core_hours: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm and configuration (today's, the selected one; the peers beside the selected DDPG-Single): final
    evaluation success and minimum horizontal distance on the test seeds, with 95% bootstrap intervals over seeds,
    and what the entrant's seeds cost (``core_hours``: :func:`heldout_core_hours`)."""
    rows = [
        {"algo": algo, "config": which, "run": run, "entrant": entrant, "metric": metric, **summarize(seeds)}
        for (algo, which, run, entrant), metrics in values.items()
        for metric, seeds in metrics.items()
    ]
    return pd.DataFrame(rows, columns=HELDOUT_COLUMNS).merge(core_hours, on=["run", "entrant"], how="left")


PAPER_CONTRASTS = (("cd_maddpg", "ddpg_single"), ("cd_maddpg", "maddpg"))
"""The paper's two comparisons (its headline; curiosity on top of MADDPG), read here between selected configurations."""


def gains_table(values: dict[HeldoutKey, dict[str, np.ndarray]]) -> pd.DataFrame:
    """What tuning bought each learner (its selected configuration minus today's, on the test seeds), how the
    selected DDPG-Single stands against each peer, and the paper's two comparisons between selected configurations:
    the difference in means with its 95% bootstrap interval (each group's seeds resampled) and the smallest difference
    these seeds can detect."""
    by_config = {(algo, which, entrant): metrics for (algo, which, _, entrant), metrics in values.items()}
    pairs = [(algo, "today") for algo in protocol.ALGORITHMS] + [("ddpg_single", peer) for peer in PEERS]
    rows = []
    for algo, baseline in pairs + list(PAPER_CONTRASTS):  # the selected configuration of ``algo`` against ``baseline``
        selected = by_config.get((algo, "selected", algo))
        if baseline == "today":
            other = by_config.get((algo, "today", algo))
        elif baseline in PEERS:
            other = by_config.get((algo, "selected", baseline))
        else:  # another learner's selected configuration
            other = by_config.get((baseline, "selected", baseline))
        if selected is None or other is None:
            continue
        for metric in HELDOUT_METRICS:
            a, b = selected[metric], other[metric]
            rows.append(
                {
                    "algo": algo,
                    "entrant": algo,
                    "baseline": baseline,
                    "metric": metric,
                    "n": a.size,
                    "n_baseline": b.size,
                    **difference_ci(a, b, relative=False),
                    "detectable": detectable_difference(a, b),
                }
            )
    return pd.DataFrame(rows, columns=GAIN_COLUMNS)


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
        f"points ({_beside_detectable(row.estimate, row.detectable)})"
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
            f" Between the selected configurations (a reading the pre-registration did not list), success: "
            f"{'; '.join(contrasts)}."
            if contrasts
            else ""
        )
    )


def _table_or_empty(path: Path, columns: list[str]) -> pd.DataFrame:
    """A committed table, or an empty one with its columns where none has been written yet."""
    return pd.read_csv(path) if path.exists() else pd.DataFrame(columns=columns)


def gains_lines(gains: pd.DataFrame) -> str:
    """The gains table as Markdown: each difference with its interval beside the smallest one its seeds can detect."""
    if gains.empty:
        return ""
    lines = [
        "",
        "What tuning bought each learner (selected minus today), where the selected DDPG-Single stands against the "
        "peers (DDPG-Single minus the peer) and, once their checks have run, the paper's two comparisons between "
        "selected configurations (CD-MADDPG minus DDPG-Single and minus MADDPG; a reading the pre-registration did not "
        "list, at the tuning budget, not the paper's): the difference of the means over the test seeds [95% bootstrap "
        "interval, each side's seeds resampled], and beside it the smallest true difference these seeds detect (a "
        "two-sided test at the 5% level, 80% power).",
        "",
        "| learner | against | success (points) | detectable | min horizontal distance (cm) | detectable |",
        "|---|---|---|---|---|---|",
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
            f"| {label(algo)} selected | {against} | "
            f"{format_ci(success['estimate'], success['ci_low'], success['ci_high'], 100, '+.0f')} | "
            f"{100 * success['detectable']:.0f} | "
            f"{format_ci(distance['estimate'], distance['ci_low'], distance['ci_high'], 100, '+.1f')} | "
            f"{100 * distance['detectable']:.1f} |"
        )
    return "\n".join(lines) + "\n" + peer_verdict(gains)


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
    """A difference in success beside the smallest one its seeds detect, in words."""
    return f"{'larger' if abs(estimate) >= detectable else 'smaller'} than the {100 * detectable:.0f} points these seeds detect"
