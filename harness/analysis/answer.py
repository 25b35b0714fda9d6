"""README's first screen: the answer in four plain sentences, generated from the committed tables so that it changes
when the results do. (1) The default settings at the paper's budget, (2) the tuned configurations on the held-out
seeds at the tuning budget, (3) the tuned configurations at the paper's budget: the pre-registered P1-P3 once all
`paper_tuned` trials are in, until then how many are, (4) which idea carries the gain at the tuning budget: the
pre-registered ablations A1-A4 and the held-out CD-MADDPG minus MADDPG at 10 seeds (C1) once their trials are in. The
numbers behind each sentence, with every interval and test, are in paper_repro.md; this screen is for a reader who
wants the answer first.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import paper_tuned as plan
from .. import protocol
from .. import tuned_ablations as ablation_plan
from ..cast import label
from . import ablation_reading, paper
from .comparisons import NO_DIFFERENCE
from .tuned_reading import trials_in
from .verdict import paper_budget, selected_trials

DEFAULT = (
    "**Default settings, the paper's budget** ({episodes:,} episodes, {seeds} seeds per learner): CD-MADDPG "
    "reached {cd} final success (95% interval {cd_low:.0f}-{cd_high:.0f}%) against the paper's {paper:.0%} and the "
    "single-agent DDPG-Single's {single}; of the paper's {claims} claims, {tally}."
)
HELDOUT = (
    "**Tuned, {episodes:,} episodes, held-out seeds**: after one equal, pre-registered search per learner, on seeds "
    "and targets the search never saw, {learners}."
)
TUNED_PENDING = (
    '**Tuned, the paper\'s budget**: pending, {done} of {total} trials in (pre-registered: paper_repro.md, "paper_tuned").'
)
TUNED = "**Tuned, the paper's budget** ({n} seeds per learner, read by the rule committed before the runs): {questions}."
QUESTION = "{words} {estimate:+.0f}{unit} (95% interval {low:+.0f} to {high:+.0f}; Holm-adjusted p = {p:.2g}): {reading}{paper}"
AGAINST_PAPER = ", against the paper's {value:+.0f}{unit}: {magnitude}"
EXPLORATORY = (
    " Not pre-registered, read as exploratory: against DDPG-Single at its default configuration (final success "
    "{default:.0%}, tuned {tuned:.0%}), {questions}."
)
QUESTION_WORDS = {
    "P1": ("CD-MADDPG's final success minus DDPG-Single's", " points"),
    "P2": ("CD-MADDPG's converged distance better than DDPG-Single's by", "%"),
    "P3": ("CD-MADDPG's final success minus MADDPG's", " points"),
    "E1": ("CD-MADDPG's final success minus DDPG-Single's", " points"),
    "E2": ("CD-MADDPG's converged distance better by", "%"),
}
READINGS = {"better": "CD-MADDPG better", "worse": "CD-MADDPG worse", NO_DIFFERENCE: "no difference detected"}
ABLATIONS_PENDING = (
    "**Which idea carries the gain, at the tuning budget**: pending, {done} of {total} trials in (pre-registered: "
    'paper_repro.md, "At the tuning budget: pre-registration").'
)
ABLATIONS = (
    "**Which idea carries the gain, at the tuning budget** ({episodes:,} episodes, {n} held-out seeds per side, "
    "ablations read by the rule committed before their runs): {contrasts}. Decoupling, a secondary contrast between "
    "two different selections: MADDPG minus DDPG-Single {decoupling}. The held-out CD-MADDPG minus MADDPG at {n} "
    "seeds: {confirmation}; on the {new} seeds added after the first five were seen, alone: {new_seeds}."
)
CONTRAST = "{estimate:+.0f} points (95% interval {low:+.0f} to {high:+.0f}; {p_kind} p = {p:.2g}): {reading}"
DECOUPLING_READINGS = {"better": "MADDPG better", "worse": "MADDPG worse", NO_DIFFERENCE: NO_DIFFERENCE}
CURIOSITY_READINGS = {"better": "with curiosity better", "worse": "with curiosity worse", NO_DIFFERENCE: NO_DIFFERENCE}
"""A1-A4 all put the side with curiosity-driven replay first."""


def answer_sentences(tables_dir: Path, runs_root: Path) -> list[str]:
    """The four sentences, from the committed `paper` tables, the held-out check, the `paper_tuned` reading and the
    reading of the ablations at the tuning budget."""
    episodes, _ = paper_budget(runs_root)
    return [
        _default(tables_dir, episodes),
        _heldout(tables_dir),
        _tuned(tables_dir, runs_root),
        ablations_sentence(tables_dir, runs_root),
    ]


def answer_section(tables_dir: Path, runs_root: Path) -> str:
    """README's first screen: the four sentences as a numbered list."""
    return "".join(f"{i}. {sentence}\n" for i, sentence in enumerate(answer_sentences(tables_dir, runs_root), 1))


def _default(tables_dir: Path, episodes: int) -> str:
    claims = pd.read_csv(tables_dir / f"{plan.BASE_PROFILE}_claims.csv", keep_default_na=False)
    final = pd.read_csv(tables_dir / f"{plan.BASE_PROFILE}_final.csv").set_index(["algo", "source", "metric"])
    cd, single = (final.loc[(algo, "final_eval", "success")] for algo in ("cd_maddpg", "ddpg_single"))
    counts = claims["verdict"].value_counts()
    return DEFAULT.format(
        episodes=episodes,
        seeds=int(cd["n"]),
        cd=f"{cd['mean']:.0%}",
        cd_low=100 * cd["ci_low"],
        cd_high=100 * cd["ci_high"],
        single=f"{single['mean']:.0%}",
        paper=paper.SUCCESS_RATE,
        claims=len(claims),
        tally=", ".join(f"{n} {verdict}" for verdict, n in counts.items()),
    )


def _heldout(tables_dir: Path) -> str:
    table = pd.read_csv(tables_dir / "tuning_heldout.csv")
    success = table[(table["metric"] == "success") & (table["entrant"] == table["algo"])].set_index(["algo", "config"])
    order = sorted(protocol.ALGORITHMS, key=lambda algo: -success.loc[(algo, "selected"), "mean"])
    learners = ", ".join(
        f"{label(a)} {success.loc[(a, 'selected'), 'mean']:.0%} (default {success.loc[(a, 'today'), 'mean']:.0%})" for a in order
    )
    return HELDOUT.format(episodes=protocol.EPISODES, learners=learners)


def _tuned(tables_dir: Path, runs_root: Path) -> str:
    selected = selected_trials(tables_dir)
    primary_csv = tables_dir / f"{plan.NAME}_primary.csv"
    if not primary_csv.exists():
        return TUNED_PENDING.format(done=trials_in(runs_root, selected), total=len(selected) * len(plan.SEEDS))
    primary = pd.read_csv(primary_csv)
    sentence = TUNED.format(n=int(primary["n"].min()), questions=_questions(primary))
    exploratory_csv = tables_dir / f"{plan.NAME}_exploratory.csv"
    if exploratory_csv.exists():
        default, tuned = (
            pd.read_csv(tables_dir / f"{name}_final.csv")
            .set_index(["algo", "source", "metric"])
            .loc[("ddpg_single", "final_eval", "success"), "mean"]
            for name in (plan.BASE_PROFILE, plan.NAME)
        )
        sentence += EXPLORATORY.format(default=default, tuned=tuned, questions=_questions(pd.read_csv(exploratory_csv)))
    return sentence


def _questions(table: pd.DataFrame) -> str:
    """Each evaluated question of a reading's table in words: estimate, interval, Holm-adjusted p and the reading."""
    questions = []
    for row in table.itertuples():
        words, unit = QUESTION_WORDS[row.id]
        questions.append(
            QUESTION.format(
                words=words,
                estimate=100 * row.estimate,
                unit=unit,
                low=100 * row.ci_low,
                high=100 * row.ci_high,
                p=row.p_holm,
                reading=READINGS[row.direction],
                paper=""
                if pd.isna(row.paper)
                else AGAINST_PAPER.format(value=100 * row.paper, unit=unit, magnitude=row.magnitude),
            )
        )
    return "; ".join(questions)


def ablations_sentence(tables_dir: Path, runs_root: Path) -> str:
    """The fourth sentence: A1-A4 and C1 (pooled, then the new seeds alone) once the reading's tables exist, else how
    many of its trials are in."""
    pooled_csv = tables_dir / "tuned_ablations.csv"
    if not pooled_csv.exists():
        done, total = ablation_reading.trials_in(runs_root, selected_trials(tables_dir))
        return ABLATIONS_PENDING.format(done=done, total=total)
    pooled = pd.read_csv(pooled_csv).set_index("id")
    new_seeds = pd.read_csv(tables_dir / "tuned_ablations_confirmation.csv").set_index("id")
    contrasts = "; ".join(f"{c.says}, {_contrast(pooled.loc[c.id], CURIOSITY_READINGS)}" for c in ablation_plan.PRIMARY)
    return ABLATIONS.format(
        episodes=protocol.EPISODES,
        n=int(pooled["n"].min()),
        contrasts=contrasts,
        decoupling=_contrast(pooled.loc["S1"], DECOUPLING_READINGS),
        confirmation=_contrast(pooled.loc["C1"], READINGS),
        new=len(ablation_plan.NEW_SEEDS),
        new_seeds=_contrast(new_seeds.loc["C1"], READINGS),
    )


def _contrast(row: pd.Series, readings: dict[str, str]) -> str:
    """One contrast of the ablation reading in words: estimate in points, interval, p (Holm-adjusted within its
    family, or uncorrected for a secondary contrast), the reading."""
    return CONTRAST.format(
        p_kind="uncorrected" if pd.isna(row["family"]) else "Holm-adjusted",
        estimate=100 * row["estimate"],
        low=100 * row["ci_low"],
        high=100 * row["ci_high"],
        p=row["p_holm"],
        reading=readings[row["direction"]],
    )
