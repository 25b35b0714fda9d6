"""Studies beyond the paper's own comparison: ablations that separate its two ideas, and the sensitivity of
the headline to values the paper leaves out (variant profiles that extend a base profile).

Pure functions of the results store; the CLI writes their tables to ``results/tables``.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..cast import label
from ..store import write_csv, write_text
from .comparisons import ABLATIONS, MEASURES, Comparison, evaluate
from .results import Results
from .stats import format_ci, summarize

ABLATIONS_BY_ID = {c.id: c for c in ABLATIONS}

# Variant profile -> (the assumption it changes, its value there). Each extends the base profile `quick`.
SENSITIVITY_VARIANTS = {
    "quick_dense": ("update schedule", "1 gradient step per 4 env steps"),
    "quick_maddpg_schedule": ("update schedule", "1 step of batch 1024 per 100 env steps (MADDPG code)"),
    "quick_reward_equal": ("reward weights", "1/3, 1/3, 1/3"),
    "quick_episode50": ("episode length", "50 steps"),
}
HEADLINE_ALGOS = ("cd_maddpg", "ddpg_single")
DISTANCE_IMPROVEMENT = Comparison(
    "sensitivity:distance", "cd_maddpg", "train_last_10pct", "min_horizontal_distance_m", False, "ddpg_single", True, rule="none"
)
"""The paper's +44% (CD-MADDPG's relative distance improvement over DDPG-Single) under each variant."""


def ablation_table(comparisons: pd.DataFrame) -> pd.DataFrame:
    """The :data:`comparisons.ABLATIONS` rows of the evaluated table, one row per contrast whose two arms were run: the
    difference (positive = the first is better) in converged minimum distance (m) and in final evaluation success,
    with 95% intervals."""
    rows = comparisons[comparisons["id"].str.startswith("ablation:")]
    out = []
    for _, pair in rows.groupby(["arm", "against"], sort=False):
        first = pair.iloc[0]
        row = {"contrast": ABLATIONS_BY_ID[first["id"]].what, "algo": first["arm"], "against": first["against"]}
        for metric, r in pair.set_index("metric").iterrows():
            row |= {f"{metric}_gain": r["estimate"], f"{metric}_ci_low": r["ci_low"], f"{metric}_ci_high": r["ci_high"]}
        row["n"] = f"{first['n']} / {first['n_against']}"
        out.append(row)
    return pd.DataFrame(out)


def sensitivity_table(root: Path, base: str = "quick", variants: dict = SENSITIVITY_VARIANTS) -> pd.DataFrame:
    """For the base profile and each variant that has results: the headline algorithms' converged minimum distance
    and final success, and CD-MADDPG's relative distance improvement over DDPG-Single (:data:`DISTANCE_IMPROVEMENT`),
    with 95% intervals."""
    rows = []
    for profile, (assumption, value) in {base: ("(base)", "as in paper_repro.md"), **variants}.items():
        try:
            results = Results.open(root, profile)
        except FileNotFoundError:
            continue
        row = {"profile": profile, "assumption": assumption, "value": value}
        for algo in HEADLINE_ALGOS:
            for source, metric, _ in MEASURES:
                s = summarize(results.scores(algo, source, metric))
                row.update(
                    {
                        f"{algo}_{metric}": s["mean"],
                        f"{algo}_{metric}_ci_low": s["ci_low"],
                        f"{algo}_{metric}_ci_high": s["ci_high"],
                        f"{algo}_n": s["n"],
                    }
                )
        d = evaluate(results, [DISTANCE_IMPROVEMENT]).reindex([0]).iloc[0]  # NaN where an arm is missing
        row.update(
            distance_improvement=d["estimate"], distance_improvement_ci_low=d["ci_low"], distance_improvement_ci_high=d["ci_high"]
        )
        rows.append(row)
    return pd.DataFrame(rows)


def _ci(value: float, low: float, high: float, scale: float = 1.0, signed: bool = False, digits: int = 2) -> str:
    return format_ci(value, low, high, scale, f"{'+' if signed else ''}.{digits}f")


def ablation_markdown(table: pd.DataFrame, profile: str) -> str:
    lines = [
        f"Profile `{profile}`. Gain of the first algorithm over the second (positive = better): converged minimum distance "
        "in cm (last 10% of training) and final evaluation success in points, mean difference [95% bootstrap interval "
        "over seeds].",
        "",
        "| what it isolates | algorithm | against | distance gain (cm) | success gain (points) | n |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        m = "min_horizontal_distance_m"
        lines.append(
            f"| {r['contrast']} | {label(r['algo'])} | {label(r['against'])} | "
            f"{_ci(r[f'{m}_gain'], r[f'{m}_ci_low'], r[f'{m}_ci_high'], 100, True, 1)} | "
            f"{_ci(r['success_gain'], r['success_ci_low'], r['success_ci_high'], 100, True, 0)} | {r['n']} |"
        )
    return "\n".join(lines) + "\n"


def sensitivity_markdown(table: pd.DataFrame) -> str:
    m = "min_horizontal_distance_m"
    lines = [
        "Converged minimum distance (cm, last 10% of training) and final evaluation success, mean [95% bootstrap interval "
        "over seeds]; last column: CD-MADDPG's relative distance improvement over DDPG-Single (the paper's +44%).",
        "",
        "| profile | assumption | value | CD-MADDPG distance | DDPG-Single distance | CD-MADDPG success | DDPG-Single "
        "success | n | distance improvement |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        cells = [_ci(r[f"{a}_{m}"], r[f"{a}_{m}_ci_low"], r[f"{a}_{m}_ci_high"], 100, digits=1) for a in HEADLINE_ALGOS]
        cells += [_ci(r[f"{a}_success"], r[f"{a}_success_ci_low"], r[f"{a}_success_ci_high"]) for a in HEADLINE_ALGOS]
        improvement = _ci(
            r["distance_improvement"], r["distance_improvement_ci_low"], r["distance_improvement_ci_high"], 100, True, 0
        )
        lines.append(
            f"| `{r['profile']}` | {r['assumption']} | {r['value']} | {' | '.join(cells)} | "
            f"{r['cd_maddpg_n']} / {r['ddpg_single_n']} | {improvement}% |"
        )
    return "\n".join(lines) + "\n"


def write_sensitivity(root: Path, out_dir: Path, base: str = "quick") -> list[Path]:
    """``<out_dir>/sensitivity.csv`` and ``.md`` from the base profile and its variants."""
    table = sensitivity_table(root, base)
    if table.empty:
        raise FileNotFoundError(f"no complete trials of profile {base!r} or its variants under {root}")
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / "sensitivity.csv", out_dir / "sensitivity.md"
    write_csv(csv_path, table)
    write_text(md_path, f"# Sensitivity of the headline to assumptions\n\n{sensitivity_markdown(table)}")
    return [csv_path, md_path]
