"""Fills the generated sections of README.md and paper_repro.md from the tables, so every number there
comes from committed results through committed code.

A generated section sits between ``<!-- BEGIN generated:NAME -->`` and ``<!-- END generated:NAME -->``;
``python -m harness report --profile quick`` (run by ``make tables``) rewrites what lies between.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..cast import RANDOM, label
from ..costs import projected_trial_hours, sweep_status, sweep_totals
from ..store import check_set, load_meta, write_text
from ..thresholds import thresholds_of
from . import ablations, paper, robustness, summary, tuned_reading, tuning, update_paths, verdict
from .answer import answer_section, word_differences_section
from .bench import summarize as summarize_bench
from .bench import update_paths_section
from .calibration import calibration_section
from .claims import claims_markdown
from .readings import ablations as ablation_reading
from .readings import heldout, paper_budget, td3_single_check
from .results import Results, stored_config
from .stats import format_ci
from .studies import ablation_markdown, sensitivity_markdown

ROOT = Path(__file__).resolve().parents[2]
PAPER_ORDER = paper.DESCENT_ORDER


def replace_section(text: str, name: str, content: str) -> str:
    """``text`` with the generated section ``name`` replaced by ``content``; refuses a document without the markers."""
    pattern = re.compile(rf"(<!-- BEGIN generated:{re.escape(name)} -->\n).*?(<!-- END generated:{re.escape(name)} -->)", re.S)
    if not pattern.search(text):
        raise ValueError(
            f"no generated section {name!r} (markers <!-- BEGIN generated:{name} --> ... <!-- END generated:{name} -->)"
        )
    return pattern.sub(lambda m: m.group(1) + content.rstrip("\n") + "\n" + m.group(2), text)


def _percent(value: float) -> str:
    return f"{value * 100:+.0f}%" if pd.notna(value) and abs(value) != float("inf") else "n/a"


def _percent_interval(low: float, high: float) -> str:
    return f"[{_percent(low)}, {_percent(high)}]" if pd.notna(low) and pd.notna(high) else "[n/a]"


def _interval(row: pd.Series, scale: float = 1.0, digits: int = 2) -> str:
    return format_ci(row["mean"], row["ci_low"], row["ci_high"], scale, f".{digits}f")


RESULTS_INTRO = (
    "Profile `{profile}`: mean over seeds [95% bootstrap interval]; final evaluation = the deterministic policy on the "
    "fixed evaluation targets after the last training episode; late evaluations = the mean of the last 10% of the "
    "evaluations (a single one where evaluations are sparse, then the same as the final one); training = the last 10% "
    "of training episodes."
)
RESULTS_HEADER = (
    "| algorithm | seeds | final eval success | late eval success | final eval min. distance (cm) | training success | "
    "training min. distance (cm) | median trial wall time (s) |\n|---|---|---|---|---|---|---|---|"
)


def results_section(tables_dir: Path, profile: str) -> str:
    """Final evaluation success and minimum distance per algorithm, with 95% intervals, seeds and run time."""
    final = pd.read_csv(tables_dir / f"{profile}_final.csv")
    runtime = pd.read_csv(tables_dir / f"{profile}_runtime.csv").set_index("algo")
    pick, late, train = (
        final[final.source == source].set_index(["algo", "metric"])
        for source in ("final_eval", "eval_last_10pct", "train_last_10pct")
    )
    lines = [RESULTS_INTRO.format(profile=profile), "", RESULTS_HEADER]
    for algo in sorted({a for a, _ in pick.index}, key=lambda a: (a in ("scripted_ik", "random"), a)):
        success, distance = pick.loc[(algo, "success")], pick.loc[(algo, "min_horizontal_distance_m")]
        t_success, t_distance = train.loc[(algo, "success")], train.loc[(algo, "min_horizontal_distance_m")]
        wall = runtime.loc[algo, "median_trial_wall_s"] if algo in runtime.index else float("nan")
        lines.append(
            f"| {label(algo)} | {int(success['n'])} | {_interval(success)} | {_interval(late.loc[(algo, 'success')])} | "
            f"{_interval(distance, 100, 1)} | {_interval(t_success)} | {_interval(t_distance, 100, 1)} | {wall:.0f} |"
        )
    return "\n".join(lines) + "\n"


VERDICT = "**What we found** (profile `{profile}`; of the paper's {claims} claims: {tally}; seeds: {seeds})."
VERDICT_CLAIM = "{claim}: ours {ours} (n = {n}), paper {paper}: **{verdict}**."
VERDICT_SINGLE = "DDPG-Single's final success rate: {rate}."
DEFAULT_CAVEAT = (
    "Every learner setting the paper leaves out is ours (paper_repro.md, assumptions), and these verdicts were made "
    "under the default (untuned) settings, which may handicap the multi-agent learners: {until}"
)
UNTIL_TUNED = "until the tuned configurations run at this budget, they speak of our settings as much as of the paper."
TUNED_IN = "the tuned configurations at this budget are read in README's answer (3) and paper_repro.md, paper_tuned."
TUNING_STUDY = (
    'The tuning study is pre-registered (paper_repro.md, "How each method is tuned"): {done} of its {total} trials have run.'
)


def verdict_section(tables_dir: Path, profile: str) -> str:
    """The detailed verdict: how the paper's claims fare at this profile, its two headline numbers against ours, n,
    what the default settings mean for them, and the tuning study's held-out check."""
    claims = pd.read_csv(tables_dir / f"{profile}_claims.csv", keep_default_na=False).set_index("claim")
    final = pd.read_csv(tables_dir / f"{profile}_final.csv")
    pick = final[final.source == "final_eval"].set_index(["algo", "metric"])
    tally = ", ".join(f"{n} {verdict}" for verdict, n in claims["verdict"].value_counts().items())
    seeds = ", ".join(f"{label(a)} {int(pick.loc[(a, 'success'), 'n'])}" for a in PAPER_ORDER if (a, "success") in pick.index)
    lines = [VERDICT.format(profile=profile, claims=len(claims), tally=tally, seeds=seeds)]
    for claim in ("CD-MADDPG final success rate", "CD-MADDPG converged minimum distance"):
        if claim in claims.index:
            row = claims.loc[claim]
            lines.append(
                VERDICT_CLAIM.format(claim=claim, ours=row["ours"], n=row["n_seeds"], paper=row["paper"], verdict=row["verdict"])
            )
    if ("ddpg_single", "success") in pick.index:
        single = pick.loc[("ddpg_single", "success")]
        lines.append(VERDICT_SINGLE.format(rate=format_ci(single["mean"], single["ci_low"], single["ci_high"], 100, ".0f", "%")))
    tuned = (tables_dir / "paper_tuned_primary.csv").exists()
    lines.append(DEFAULT_CAVEAT.format(until=TUNED_IN if tuned else UNTIL_TUNED))
    trials = tables_dir / "tuning_trials.csv"
    done = len(pd.read_csv(trials)) if trials.exists() else 0
    lines.append(TUNING_STUDY.format(done=done, total=tuning.protocol.TRIALS * len(tuning.protocol.ALGORITHMS)))
    lines.append(heldout.heldout_sentence(tables_dir))
    return " ".join(line for line in lines if line) + "\n"


SOURCE_NAMES = {
    "final_eval": "final evaluation",
    "eval_last_10pct": "last 10% of evaluations",
    "train_last_10pct": "last 10% of training",
}


HEADLINE_INTRO = (
    "Profile `{profile}`; positive = CD-MADDPG better. Paper: +{success:.0%} success rate, +{distance:.0%} distance accuracy."
)
HEADLINE_NONE = "No complete trials of both CD-MADDPG and DDPG-Single in profile `{profile}` yet."
HEADLINE_HEADER = (
    "| measured on | quantity | CD-MADDPG | DDPG-Single | improvement (absolute) | improvement (relative) | n | paper |\n"
    "|---|---|---|---|---|---|---|---|"
)


def headline_section(tables_dir: Path, profile: str) -> str:
    """The paper's two comparisons, CD-MADDPG against DDPG-Single, absolute and relative, with intervals."""
    head = pd.read_csv(tables_dir / f"{profile}_headline.csv")
    claimed = paper.HEADLINE
    lines = [
        HEADLINE_INTRO.format(profile=profile, success=claimed["success"], distance=claimed["min_horizontal_distance_m"]),
        "",
    ]
    if head.empty:
        return "\n".join(lines + [HEADLINE_NONE.format(profile=profile)]) + "\n"
    lines.append(HEADLINE_HEADER)
    for _, row in head.iterrows():
        success = row["metric"] == "success"
        scale, unit = (1.0, "") if success else (100.0, " cm")
        name = "success rate" if success else "min. distance"
        lines.append(
            f"| {SOURCE_NAMES[row['source']]} | {name} | "
            f"{row['cd_maddpg_mean'] * scale:.2f}{unit} | {row['ddpg_single_mean'] * scale:.2f}{unit} | "
            f"{format_ci(row['improvement_abs'], row['abs_ci_low'], row['abs_ci_high'], scale, '+.2f', unit)} | "
            f"{_percent(row['improvement_rel'])} {_percent_interval(row['rel_ci_low'], row['rel_ci_high'])} | "
            f"{row['n_cd_maddpg']} / {row['n_ddpg_single']} | +{row['paper_improvement'] * 100:.0f}% |"
        )
    return "\n".join(lines) + "\n"


def runtime_section(tables_dir: Path, profiles: list[str]) -> str:
    """Measured wall time of each profile's sweep: the sum of its trials' wall times, and per trial."""
    lines = [
        "| profile | trials | sum of trial wall times (min) | slowest algorithm's median trial (min) | CPU |",
        "|---|---|---|---|---|",
    ]
    for profile in profiles:
        path = tables_dir / f"{profile}_runtime.csv"
        if not path.exists():
            continue
        runtime = pd.read_csv(path)
        cpus = " + ".join(sorted({cpu for row in runtime["cpu"] for cpu in row.split(" + ")}))
        lines.append(
            f"| {profile} | {int(runtime['trials'].sum())} | {runtime['total_wall_s'].sum() / 60:.0f} | "
            f"{runtime['median_trial_wall_s'].max() / 60:.1f} | {cpus} |"
        )
    return "\n".join(lines) + "\n" + RUNTIME_NOTE


RUNTIME_NOTE = "\nWith `JOBS=2` two trials run at once, so a sweep takes about half the sum.\n"


def figures_section(tables_dir: Path, profile: str) -> str:
    """Each of the paper's figures 5-9: what its text says, our values at the end of training, and our figure."""
    final = pd.read_csv(tables_dir / f"{profile}_final.csv")
    tail = final[final.source == "train_last_10pct"].set_index(["algo", "metric"])
    seeds = ", ".join(
        f"{label(a)} {int(tail.loc[(a, 'success'), 'n'])}" if (a, "success") in tail.index else f"{label(a)} 0"
        for a in PAPER_ORDER
    )
    lines = [
        FIGURES_INTRO.format(profile=profile, seeds=seeds),
        "",
        "| figure | the paper's text | ours | our figure |",
        "|---|---|---|---|",
    ]
    for f in paper.FIGURES:
        values = [
            f"{label(a)} {_interval(tail.loc[(a, f.column)], f.table_scale, 1)}{f.unit}"
            for a in PAPER_ORDER
            if (a, f.column) in tail.index
        ]
        lines.append(
            f"| {f.number} | {f.says} | {'; '.join(values)} | [{profile}_{f.stem}.png](figures/{profile}_{f.stem}.png) |"
        )
    return "\n".join(lines) + "\n\n" + FIGURES_NOTE.format(profile=profile)


FIGURES_INTRO = (
    "Profile `{profile}`; ours: mean over seeds of the last 10% of training episodes [95% bootstrap interval]; seeds: {seeds}."
)
FIGURES_NOTE = (
    "Figure 5 plots training success (the exploring policy's episodes, a trailing mean); beside it, "
    "[`{profile}_fig5_evaluation_success.png`](figures/{profile}_fig5_evaluation_success.png) plots the deterministic "
    "policy's success on the fixed evaluation targets at each evaluation, whose last point is the headline final "
    "success. Figures 7-9 mark the success thresholds; the paper's values are drawn on the paper's task only, and a "
    "success figure in which no learner succeeds says so.\n"
)


DIAGNOSTICS = """\
[`{profile}_diagnostics.png`](figures/{profile}_diagnostics.png) shows, per learner and at the end of each evaluation \
interval, the mean over seeds of that interval's update means: the critic loss (per agent, log scale), the mean Q of \
the sampled batch, the critic's gradient norm before clipping (log scale; dotted: the clip norm, {clip:g}) and the \
share of critic updates whose gradient norm exceeded the clip norm and was scaled down to it. Its n is the seeds \
whose trials recorded diagnostics ({seeds}; the trials trained before diagnostics were recorded have none), a subset \
of the seeds the tables read. Over those seeds' training, the share of critic updates clipped was {shares} (mean \
over intervals; lowest interval in brackets){reading} The clip norm is one of the knobs the tuning study searched \
(`harness/protocol.py`; its selections in "How each method is tuned").
"""
MOSTLY_CLIPPED = (
    ": with the gradient clipped on most updates, a critic's step is set by the clip norm more than by its learning "
    "rate, so the verdicts are verdicts on that setting (ours: the paper gives none)."
)
MOSTLY_CLIPPED_SHARE = 0.5
"""Above this share for every learner, the figure says the clip norm sets the critics' steps."""


def diagnostics_section(runs_root: Path, profile: str) -> str:
    """What the profile's diagnostics figure shows, its n per learner, and how often the critics' gradients were
    clipped (from the trials' ``diagnostics.parquet``)."""
    results = Results.open(runs_root, profile)
    diagnostics = results.table("diagnostics")
    if diagnostics.empty:
        raise FileNotFoundError(f"no diagnostics in the trials of profile {profile!r} under {runs_root}")
    order = [a for a in PAPER_ORDER if a in set(diagnostics["algo"])]
    by_algo = diagnostics.groupby("algo")
    total = results.meta.groupby("algo")["seed"].nunique()
    seeds = ", ".join(f"{label(a)} {by_algo.get_group(a)['seed'].nunique()} of {total[a]}" for a in order)
    shares = ", ".join(
        f"{label(a)} {by_algo.get_group(a)['critic_clipped'].mean():.0%} ({by_algo.get_group(a)['critic_clipped'].min():.0%})"
        for a in order
    )
    mostly = by_algo["critic_clipped"].mean().min() > MOSTLY_CLIPPED_SHARE
    clip = results.config().learner.grad_clip_norm
    return DIAGNOSTICS.format(profile=profile, clip=clip, seeds=seeds, shares=shares, reading=MOSTLY_CLIPPED if mostly else ".")


ANIMATIONS_INTRO = (
    "Each learner's final policy on the first {targets} evaluation targets of profile `{profile}` (the same targets for "
    "every algorithm, reset as in the evaluations). The seed shown is the one whose final evaluation success is the "
    "algorithm's median over its seeds (the lower middle one for an even number; ties by seed). Regenerate with "
    "`make animations PROFILE={profile}`; replay any other trial with `python -m harness replay RUN_DIR`."
)
ANIMATIONS_PER_TARGET = "Per target, in order (final horizontal distance, cup angle):"


def animations_section(tables_dir: Path, profile: str) -> str:
    """The README's animations (``<profile>_animations.csv``, written by ``make animations``): each learner's final
    policy of its median seed on the profile's first evaluation targets, with the rule that chose them."""
    table = pd.read_csv(tables_dir / f"{profile}_animations.csv")
    order = [a for a in PAPER_ORDER if a in set(table.algo)] + sorted(set(table.algo) - set(PAPER_ORDER))
    targets = int(table.target.nunique())
    cells, outcomes = [], []
    for algo in order:
        rows = table[table.algo == algo].sort_values("target")
        first = rows.iloc[0]
        cells.append(
            f"![{first.label}]({first.animation})<br>{first.label}: seed {first.seed} of {first.seeds}, "
            f"final evaluation success {100 * first.final_eval_success:.0f}%"
        )
        outcomes.append(
            "; ".join(
                f"{'success' if r.success else 'no success'} ({100 * r.final_horizontal_distance_m:.1f} cm, "
                f"{r.final_angle_deg:.0f} deg)"
                for r in rows.itertuples()
            )
        )
    lines = [ANIMATIONS_INTRO.format(targets=targets, profile=profile), ""]
    for start in range(0, len(cells), 2):
        pair = cells[start : start + 2]
        lines += ["| " + " | ".join(pair) + " |", "|" + "---|" * len(pair)] if start == 0 else ["| " + " | ".join(pair) + " |"]
    lines += ["", ANIMATIONS_PER_TARGET, ""]
    lines += [f"- {table[table.algo == a].iloc[0].label}: {o}" for a, o in zip(order, outcomes)]
    return "\n".join(lines) + "\n"


def paper_estimate_section(
    tables_dir: Path,
    measured: tuple[str, ...] = ("quick", "quick_dense", "quick_maddpg_schedule"),
    target: str = "paper",
    jobs: int = 2,
) -> str:
    """Wall time of one ``target`` trial per algorithm and of the whole sweep under each measured profile's update
    schedule, from the seconds per env step that profile's trials took (run with ``--jobs 2``), at the target's budget."""
    runs = tables_dir.parent / "runs"
    goal = stored_config(runs, target)
    episodes, steps, seeds = goal.train.episodes, goal.env.max_episode_steps, goal.train.seeds
    train_steps = episodes * steps
    lines = [
        f"From each profile's measured wall time per training env step (`--jobs 2`, evaluation included), scaled to "
        f"`{target}`'s budget: {episodes:,} episodes of at most {steps} steps "
        f"({train_steps / 1e6:.1f} M steps, an upper bound: successes end episodes early), {seeds} seeds, "
        f"--jobs {jobs}. `{target}` itself uses one gradient step per {goal.learner.train_every} env steps.",
        "",
        "| update schedule (measured on) | " + " | ".join(f"{label(a)} trial (h)" for a in PAPER_ORDER) + " | whole sweep (h) |",
        "|---|" + "---|" * (len(PAPER_ORDER) + 1),
    ]
    for profile in measured:
        path = tables_dir / f"{profile}_runtime.csv"
        if not path.exists():
            continue
        runtime = pd.read_csv(path).set_index("algo")
        if not set(PAPER_ORDER) <= set(runtime.index):
            continue
        learner = stored_config(runs, profile).learner
        hours = projected_trial_hours(runtime, PAPER_ORDER, train_steps)
        sweep = sum(hours.values()) * seeds / jobs
        lines.append(
            f"| 1 step of {learner.batch_size} per {learner.train_every} (`{profile}`) | "
            + " | ".join(f"{hours[a]:.2f}" for a in PAPER_ORDER)
            + f" | **{sweep:.1f}** |"
        )
    return "\n".join(lines) + "\n"


def bench_section(bench_dir: Path) -> str:
    """The newest committed benchmark run's summary (targets, ratios and end-to-end shares), from its JSON, its
    headings one level down (the section sits under a heading of paper_repro.md's own)."""
    runs = sorted(bench_dir.glob("*.json"))
    if not runs:
        raise FileNotFoundError(f"no benchmark results under {bench_dir}; run make bench")
    summary = summarize_bench(runs[-1]).split("\n", 2)[2].replace("\n## ", "\n### ")
    return f"From `results/bench/{runs[-1].name}` (`make bench`):\n\n" + summary


TOLERANCE_INTRO = (
    "Profile `{profile}`: mean over seeds of the final policies' success on the evaluation targets "
    "([figure](figures/{profile}_tolerance.png); table `results/tables/{profile}_tolerance.csv`)."
)


def tolerance_section(tables_dir: Path, profile: str, runs_root: Path) -> str:
    """Final-policy success at the profile's thresholds and with each threshold doubled (from the tolerance table)."""
    table = pd.read_csv(tables_dir / f"{profile}_tolerance.csv")
    base = thresholds_of(stored_config(runs_root, profile).env)

    def rate(algo: str, criterion: str, value: float) -> str:
        rows = table[(table.algo == algo) & (table.criterion == criterion) & np.isclose(table.threshold, value)]
        return f"{rows['success_rate'].mean():.2f}" if len(rows) else "-"

    lines = [
        TOLERANCE_INTRO.format(profile=profile),
        "",
        f"| algorithm | thresholds as set ({base['horizontal_m'] * 100:g} cm, 0-{base['height_max_m'] * 100:g} cm, "
        f"{base['angle_deg']:g} deg) "
        "| horizontal doubled | height band doubled | angle doubled |",
        "|---|---|---|---|---|",
    ]
    for algo in PAPER_ORDER + tuple(sorted(set(table.algo) - set(PAPER_ORDER))):
        if algo in set(table.algo):
            cells = [rate(algo, "horizontal_m", base["horizontal_m"])] + [rate(algo, c, 2 * v) for c, v in base.items()]
            lines.append(f"| {label(algo)} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def sweep_status_section(runs_dir: Path, profile: str, seeds: int | None = None, jobs: int = 2) -> str:
    """Complete trials of a profile per algorithm (those in ``runs_dir``), against the ``seeds`` it asks for (by
    default the number its trials recorded), the compute left and the whole sweep's cost (:func:`costs.sweep_status`)."""
    if seeds is None:
        seeds = stored_config(runs_dir, profile).train.seeds
    try:
        meta = load_meta(runs_dir, profile)
    except FileNotFoundError:
        meta = pd.DataFrame(columns=["algo", "seed", "wall_time_s"])
    algos = (*PAPER_ORDER, RANDOM)  # the random policy: the floor the claim "DDPG fails to learn" is judged against
    status = sweep_status(meta, seeds, algos)
    lines = [
        f"| algorithm | complete seeds (of {seeds}) | which | median cost per trial (core-min) | trials left |",
        "|---|---|---|---|---|",
    ]
    for r in status.itertuples():
        wall = f"{r.median_cost_s / 60:.0f}" if not np.isnan(r.median_cost_s) else "-"
        lines.append(f"| {label(r.algo)} | {len(r.seeds)} | {', '.join(map(str, r.seeds)) or '-'} | {wall} | {r.left} |")
    totals = sweep_totals(status, seeds)
    unknown = [label(a) for a in totals.unknown]
    if totals.left_trials and len(unknown) < len(algos):
        left_h = totals.left_s / 3600
        not_counted = f" (not counting {', '.join(unknown)}: no complete trial to time yet)." if unknown else "."
        lines += ["", SWEEP_LEFT.format(trials=totals.left_trials, hours=left_h, jobs=jobs, wall=left_h / jobs) + not_counted]
    elif totals.left_trials:
        lines += ["", f"Left: {totals.left_trials} trials (none complete yet to time)."]
    if not np.isnan(totals.whole_s):
        whole_h = totals.whole_s / 3600
        lines += ["", SWEEP_WHOLE.format(seeds=seeds, hours=whole_h, jobs=jobs, wall=whole_h / jobs)]
    stacked = ", ".join(f"{label(a)} (K = {k})" for a, k in totals.stacked)
    lines += ["", SWEEP_COSTS + (f": {stacked}." if stacked else " (none yet: every cost above is of a trial trained alone).")]
    return "\n".join(lines) + "\n"


SWEEP_LEFT = "Left: {trials} trials, at the median costs above about {hours:.1f} h of one core, {wall:.1f} h with `--jobs {jobs}`"
SWEEP_WHOLE = (
    "The whole sweep ({seeds} seeds of each) at these costs: {hours:.1f} h of one core, {wall:.1f} h with `--jobs {jobs}`."
)
SWEEP_COSTS = (
    "A trial's cost is its wall time, or for seeds trained together (`--stack K`) the group's wall time (its last "
    "seed's) shared by its K seeds; where an algorithm has stacked trials only those are timed"
)


RUNTIME_PROFILES = ["smoke", "quick", "quick_dense", "quick_maddpg_schedule", "paper"]


def section_builders(tables_dir: Path, profile: str, runs_root: Path | None = None) -> dict[str, Callable[[], str]]:
    """Name -> builder of every generated section that ``profile``'s tables (and the shared ones) can fill, from the
    tables in ``tables_dir`` and the trials under ``runs_root`` (default: the committed store beside the tables)."""
    runs = tables_dir.parent / "runs" if runs_root is None else runs_root

    def table(name: str, **kwargs) -> pd.DataFrame:
        return pd.read_csv(tables_dir / f"{name}.csv", **kwargs)

    return {
        f"{profile}_results": lambda: results_section(tables_dir, profile),
        f"{profile}_verdict": lambda: verdict_section(tables_dir, profile),
        f"{profile}_headline": lambda: headline_section(tables_dir, profile),
        f"{profile}_claims": lambda: claims_markdown(table(f"{profile}_claims", keep_default_na=False), profile),
        f"{profile}_ablations": lambda: ablation_markdown(table(f"{profile}_ablations"), profile),
        f"{profile}_figures": lambda: figures_section(tables_dir, profile),
        f"{profile}_diagnostics": lambda: diagnostics_section(runs, profile),
        f"{profile}_tolerance": lambda: tolerance_section(tables_dir, profile, runs),
        f"{profile}_animations": lambda: animations_section(tables_dir, profile),
        "sensitivity": lambda: sensitivity_markdown(table("sensitivity")),
        "runtime": lambda: runtime_section(tables_dir, RUNTIME_PROFILES),
        "paper_estimate": lambda: paper_estimate_section(tables_dir),
        "bench": lambda: bench_section(tables_dir.parent / "bench"),
        "update_paths_bench": lambda: update_paths_section(tables_dir.parent / "bench" / "update_paths"),
        "paper_status": lambda: sweep_status_section(runs, "paper"),
        "tuning_preregistration": tuning.preregistration_section,
        "tuning_estimate": lambda: tuning.estimate_section(runs),
        "tuning_results": lambda: tuning.results_section(tables_dir),
        "tuning_heldout": lambda: heldout.heldout_section(tables_dir),
        "paper_tuned_preregistration": lambda: verdict.preregistration_section(tables_dir),
        "paper_tuned_progress": lambda: verdict.progress_section(tables_dir, runs),
        "paper_tuned_reading": lambda: tuned_reading.reading_section(tables_dir, runs),
        "answer": lambda: answer_section(tables_dir, runs),
        "verdict_words": lambda: word_differences_section(tables_dir),
        "summary_compute": lambda: summary.compute_section(runs, tables_dir, tables_dir.parent / "calibration"),
        "summary_results": lambda: summary.results_section(tables_dir, runs),
        "calibration": lambda: calibration_section(tables_dir),
        "tuned_ablations_preregistration": ablations.preregistration_section,
        "tuned_ablations_reading": lambda: ablation_reading.reading_section(tables_dir, runs),
        "update_paths": lambda: update_paths.reading_section(tables_dir, runs),
        "robustness": lambda: robustness.fragility_section(tables_dir),
        "paper_budget_preregistration": lambda: paper_budget.preregistration_section(ROOT),
        "paper_budget_reading": lambda: paper_budget.reading_section(tables_dir, runs),
        "td3_single_check": lambda: td3_single_check.section(tables_dir),
    }


DOCUMENTS = (ROOT / "README.md", ROOT / "paper_repro.md")


def update_documents(
    tables_dir: Path,
    profile: str,
    documents: tuple[Path, ...] = DOCUMENTS,
    shared: bool = True,
    runs_root: Path | None = None,
    say: Callable[[str], None] = print,
) -> list[Path]:
    """Rewrites the generated sections for ``profile`` wherever the documents have them (with ``shared``, the
    committed documents: also the sections built from several profiles and the committed store, run time,
    estimates, bench, sweep status). Every section is built before any document is written: for the committed
    documents a missing table changes nothing (FileNotFoundError naming it); for a store of one's own
    (``shared`` False) a section whose table the store lacks is left as it was, with one line through ``say``."""
    if not (tables_dir / f"{profile}_final.csv").exists():
        raise FileNotFoundError(f"no tables of profile {profile!r} in {tables_dir}: run make tables PROFILE={profile} first")
    check_set(tables_dir, profile)  # never the new tables of a killed aggregate beside the old ones
    sections = section_builders(tables_dir, profile, runs_root)
    if not shared:
        sections = {name: build for name, build in sections.items() if name.startswith(f"{profile}_")}
    filled = {}
    for path in documents:
        text = original = path.read_text()
        for name, build in sections.items():
            if f"<!-- BEGIN generated:{name} -->" not in text:
                continue
            try:
                text = replace_section(text, name, build())
            except FileNotFoundError as missing:
                if shared:
                    raise
                say(f"skipped section {name} of {path.name}: {missing}")
        if text != original:
            filled[path] = text
    for path, text in filled.items():
        write_text(path, text)
    return list(filled)
