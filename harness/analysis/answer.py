"""README's first screen: the answer in plain words (at most :data:`MAX_WORDS`), then numbered details (each at most
:data:`MAX_DETAIL_WORDS`), all generated from the committed tables so that they change when the results do.

The plain answer goes in the order a reader needs: the levels CD-MADDPG reaches tuned at the paper's budget against
the paper's, who else reaches them, the paper's margin over DDPG-Single against the better of DDPG-Single's two
measured configurations (its default: the tuned one fails at that budget), what the ablations allow one to say of
curiosity, and what does differ at the tuning budget, said as a difference between two selections. Every verdict
is a word of :mod:`.words` read on its named interval; every number stands beside what it is compared with.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .. import paper_tuned as plan
from .. import protocol
from .. import tuned_ablations as ablation_plan
from ..cast import label
from ..study import selected_trials
from . import paper, robustness, words
from .readings import ablations as ablation_reading
from .tuned_reading import trials_in
from .verdict import paper_budget

MAX_WORDS, MAX_DETAIL_WORDS = 100, 60
FIGURE = (
    "![Training success of each learner, default (dotted) and tuned (solid), at the paper's budget]"
    "(figures/paper_tuned_default_tuned.png)"
)
PLAIN = (
    "Tuned at the paper's budget ({episodes:,} episodes, {n} seeds), CD-MADDPG reaches {success} success "
    "({success_word} {paper_success}) and {distance} distance ({distance_word} {paper_distance}); {others}. Its "
    "margin over DDPG-Single's better configuration (default) is {margin} (paper {paper_margin}): "
    "{margin_word}{margin_final}. At {tune:,} episodes {curiosity}; selected {leaders} lead DDPG-Single ({single}), "
    "differences between selections."
)
PLAIN_PENDING = (
    "The answer at the paper's budget is pending: {done} of {total} `paper_tuned` trials are in (pre-registered: "
    'paper_repro.md, "paper_tuned").'
)
OTHERS = "{names} reach {paper_success} within their intervals"
"""Who else reaches the paper's success: tuned learners first (named bare, after the word "tuned"), the default
DDPG-Single last."""
CURIOSITY = "{who} a difference (MADDPG-family gains above {bound:.0f} points excluded)"
ON_ANOTHER_FINAL = ", {difference} on the last 4 evaluations: depends on the final"
ONE_SEED = ": rests on one seed"
CURIOSITY_PENDING = "the curiosity ablations are pending ({done} of {total} trials in)"
DETAILS = (
    (
        "**The pre-registered reading** (tuned against tuned, {episodes:,} episodes): CD-MADDPG minus DDPG-Single "
        "{p1} (Holm p = {p1_holm:.2g}): {p1_word}, against a tuned DDPG-Single at {tuned_single} whose default "
        "reaches {default_single}; distance {p2}: {p2_word}; CD-MADDPG minus MADDPG {p3}: {p3_word}."
    ),
    (
        "**Default settings** (untuned, {episodes:,} episodes, {n} seeds): CD-MADDPG {cd_default} against the "
        "paper's {paper_success} ({cd_default_word}), DDPG-Single {single_default}; {consistent} of the paper's "
        "{claims} claims consistent with the paper's (paper_repro.md, the claims table)."
    ),
    "**Tuned, {tune:,} episodes, held-out seeds** (final success, selected against default): {heldout}.",
    (
        "**Curiosity ablations** ({tune:,} episodes, {n_ablation} seeds a side, pre-registered, curiosity's side first, "
        "points): {ablations}{bound}."
    ),
    (
        "**Between selections at {tune:,} episodes** (not decoupling alone): MADDPG minus DDPG-Single {s1} "
        "(uncorrected): {s1_word}; tuned DDPG, decoupled without a central critic, is at {ddpg_heldout} there and "
        "{ddpg_tuned} at {episodes:,} episodes. CD-MADDPG minus MADDPG {c1}: {c1_word}, where the pre-registered Holm "
        "test reads {c1_direction} (p = {c1_holm:.2g}){c1_fragile}."
    ),
)
DETAIL_PENDING = "**The pre-registered reading at the paper's budget**: pending, {done} of {total} trials in."
ABLATION_WORDS = {
    "A1": "against uniform replay",
    "A2": "against TD-error PER",
    "A3": "added to MADDPG",
    "A4": "added to DDPG-Single",
}
"""A1-A4 in the fewest words that still say what each isolates (harness/tuned_ablations.py says it in full)."""
MADDPG_FAMILY = ("A1", "A2", "A3")
"""The ablations made in a MADDPG-family configuration (CD-MADDPG's, MADDPG's): the curiosity bound's contrasts."""


def _percent(value: float) -> str:
    """A rate in whole percent, with a decimal where rounding would claim 100% or 0%."""
    shown = f"{value:.0%}"
    return f"{value:.1%}" if shown in ("100%", "0%") and 0 < value < 1 else shown


def _named(row: pd.Series) -> tuple[float, float]:
    """A contrast row's named interval (:func:`.words.named_interval`)."""
    return words.named_interval(row["ci_low"], row["ci_high"], row.get("welch_low", math.nan), row.get("welch_high", math.nan))


def _difference(row: pd.Series, unit: str = " points") -> str:
    """A difference and its named interval in whole points (or percent): ``+2 points [-11, +15]``."""
    low, high = _named(row)
    return f"{100 * row['estimate']:+.0f}{unit} [{100 * low:+.0f}, {100 * high:+.0f}]"


def _word(row: pd.Series, paper_value: float | None = None) -> str:
    """The two-sided word of a contrast on its named interval, with the detectable difference where none is."""
    low, high = _named(row)
    word = words.difference_word(low, high, paper_value)
    word = {"better": f"{label(row['arm'])} better", "worse": f"{label(row['arm'])} worse"}.get(word, word)
    if word == words.NO_DIFFERENCE:
        word += f" (detectable {100 * row['detectable_t']:.0f})"
    return word


def _final(tables_dir: Path, name: str) -> pd.DataFrame:
    return pd.read_csv(tables_dir / f"{name}_final.csv").set_index(["algo", "source", "metric"])


SUCCESS, DISTANCE = ("final_eval", "success"), ("train_last_10pct", "min_horizontal_distance_m")


def _level(final: pd.DataFrame, algo: str, measure: tuple[str, str]) -> pd.Series:
    return final.loc[(algo, *measure)]


def plain_answer(tables_dir: Path, runs_root: Path) -> str:
    """The plain answer: one paragraph of at most :data:`MAX_WORDS` words."""
    selected = selected_trials(tables_dir)
    if not (tables_dir / f"{plan.NAME}_exploratory.csv").exists():
        return PLAIN_PENDING.format(done=trials_in(runs_root, selected), total=len(selected) * len(plan.SEEDS))
    episodes, _ = paper_budget(runs_root)
    tuned, default = _final(tables_dir, plan.NAME), _final(tables_dir, plan.BASE_PROFILE)
    claims = pd.read_csv(tables_dir / f"{plan.NAME}_claims.csv", keep_default_na=False).set_index("claim")
    cd_success, cd_distance = _level(tuned, "cd_maddpg", SUCCESS), _level(tuned, "cd_maddpg", DISTANCE)
    e1 = pd.read_csv(tables_dir / f"{plan.NAME}_exploratory.csv").set_index("id").loc["E1"]
    heldout = _heldout_success(tables_dir)
    leaders = sorted(("maddpg", "cd_maddpg"), key=lambda a: -heldout[a]["selected"])
    return PLAIN.format(
        episodes=episodes,
        n=int(cd_success["n"]),
        success=_percent(cd_success["mean"]),
        distance=f"{100 * cd_distance['mean']:.2f} cm",
        paper_success=f"{paper.SUCCESS_RATE:.0%}",
        success_word=claims.loc["CD-MADDPG final success rate", "verdict"],
        paper_distance=f"{100 * paper.MIN_DISTANCE_M:g} cm",
        distance_word=claims.loc["CD-MADDPG converged minimum distance", "verdict"],
        others=_others(tuned, default),
        margin=_difference(e1),
        paper_margin=f"{100 * paper.HEADLINE['success']:+.0f}",
        margin_word=_word(e1, paper.HEADLINE["success"]),
        margin_final=_on_another_final(tables_dir, plan.NAME, "E1"),
        curiosity=curiosity_clause(tables_dir, runs_root),
        tune=protocol.EPISODES,
        leaders=" and ".join(f"{label(a)} ({_percent(heldout[a]['selected'])})" for a in leaders),
        single=_percent(heldout["ddpg_single"]["selected"]),
    )


def _robustness_row(tables_dir: Path, reading: str, contrast: str, source: str) -> pd.Series | None:
    """One row of a committed robustness table (:mod:`.robustness`), None before it exists."""
    path = tables_dir / f"{reading}_robustness.csv"
    if not path.exists():
        return None
    table = pd.read_csv(path, keep_default_na=False, na_values=[""])
    rows = table[(table["id"] == contrast) & (table["source"] == source)]
    return rows.iloc[0] if len(rows) else None


def _on_another_final(tables_dir: Path, reading: str, contrast: str) -> str:
    """Where a registered verdict depends on the final: its estimate on the mean of the last 4 evaluations."""
    fragile = robustness.fragilities(tables_dir).get((reading, contrast))
    row = _robustness_row(tables_dir, reading, contrast, "eval_last_4")
    if fragile is None or not fragile.depends_on_the_final or row is None:
        return ""
    return ON_ANOTHER_FINAL.format(difference=_difference(row, ""))


def _one_seed(tables_dir: Path, reading: str, contrast: str) -> str:
    """``: rests on one seed`` where leaving one seed out changes the registered verdict."""
    fragile = robustness.fragilities(tables_dir).get((reading, contrast))
    return ONE_SEED if fragile is not None and fragile.rests_on_one_seed else ""


def _others(tuned: pd.DataFrame, default: pd.DataFrame) -> str:
    """Who else reaches the paper's success: the other tuned learners and the default DDPG-Single whose interval (the
    wider of bootstrap and t) reaches the paper's value."""
    candidates = [(label(a), _level(tuned, a, SUCCESS)) for a in ("maddpg", "ddpg", "ddpg_single")]
    candidates.append((f"default {label('ddpg_single')}", _level(default, "ddpg_single", SUCCESS)))
    reach = [
        (name, f"{name} ({_percent(row['mean'])})")
        for name, row in sorted(candidates, key=lambda c: -c[1]["mean"])
        if row["ci_high"] >= paper.SUCCESS_RATE
    ]
    if not reach:
        return f"no other learner's interval reaches {paper.SUCCESS_RATE:.0%}"
    tuned_ones = [shown for name, shown in reach if not name.startswith("default ")]
    default_ones = [shown for name, shown in reach if name.startswith("default ")]
    parts = ([f"tuned {', '.join(tuned_ones)}"] if tuned_ones else []) + default_ones
    names = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    return OTHERS.format(names=names, paper_success=f"{paper.SUCCESS_RATE:.0%}")


BOUND_LOO = "; the {bound}-point bound is {loo:.0f} leaving one seed out"


def _bound_loo(tables_dir: Path) -> str:
    """The curiosity bound with one seed left out, from the ablations' robustness table ("" before it exists)."""
    row = _robustness_row(
        tables_dir, "tuned_ablations", f"bound:{robustness.BOUND_IDS[0]}-{robustness.BOUND_IDS[-1]}", "final_eval"
    )
    if row is None:
        return ""
    return BOUND_LOO.format(
        bound=math.ceil(100 * row["estimate"]), loo=math.ceil(100 * (row["estimate"] + row["loo_largest_change"]))
    )


def curiosity_bound(pooled: pd.DataFrame) -> float:
    """The largest curiosity gain the MADDPG-family ablations leave open, in points: the highest Welch upper bound
    of A1-A3 (each oriented with curiosity's side first), rounded up."""
    return math.ceil(100 * max(float(pooled.loc[i, "welch_high"]) for i in MADDPG_FAMILY))


def curiosity_clause(tables_dir: Path, runs_root: Path) -> str:
    pooled_csv = tables_dir / "tuned_ablations.csv"
    if not pooled_csv.exists():
        done, total = ablation_reading.trials_in(runs_root, selected_trials(tables_dir))
        return CURIOSITY_PENDING.format(done=done, total=total)
    pooled = pd.read_csv(pooled_csv).set_index("id")
    primary = [c.id for c in ablation_plan.PRIMARY]
    detected = sum(words.difference_word(*_named(pooled.loc[i])) != words.NO_DIFFERENCE for i in primary)
    who = "no curiosity ablation detects" if not detected else f"{detected} of {len(primary)} curiosity ablations detect"
    return CURIOSITY.format(who=who, bound=curiosity_bound(pooled))


def _heldout_success(tables_dir: Path) -> dict[str, dict[str, float]]:
    """Each learner's mean held-out final success, per configuration (``today``, ``selected``)."""
    table = pd.read_csv(tables_dir / "tuning_heldout.csv")
    success = table[(table["metric"] == "success") & (table["entrant"] == table["algo"])]
    return {algo: dict(zip(rows["config"], rows["mean"])) for algo, rows in success.groupby("algo")}


def details(tables_dir: Path, runs_root: Path) -> list[str]:
    """The numbered details, each at most :data:`MAX_DETAIL_WORDS` words; the rest is in paper_repro.md."""
    episodes, _ = paper_budget(runs_root)
    default = _final(tables_dir, plan.BASE_PROFILE)
    heldout = _heldout_success(tables_dir)
    claims = pd.read_csv(tables_dir / f"{plan.BASE_PROFILE}_claims.csv", keep_default_na=False)
    cd_default = _level(default, "cd_maddpg", SUCCESS)
    order = sorted(protocol.ALGORITHMS, key=lambda a: -heldout[a]["selected"])
    items = []
    primary_csv = tables_dir / f"{plan.NAME}_primary.csv"
    if primary_csv.exists():
        primary = pd.read_csv(primary_csv).set_index("id")
        tuned = _final(tables_dir, plan.NAME)
        items.append(
            DETAILS[0].format(
                episodes=episodes,
                p1=_difference(primary.loc["P1"]),
                p1_holm=primary.loc["P1", "p_holm"],
                p1_word=_word(primary.loc["P1"], paper.HEADLINE["success"]),
                tuned_single=_percent(_level(tuned, "ddpg_single", SUCCESS)["mean"]),
                default_single=_percent(_level(default, "ddpg_single", SUCCESS)["mean"]),
                p2=_difference(primary.loc["P2"], "%"),
                p2_word=_word(primary.loc["P2"], paper.HEADLINE["min_horizontal_distance_m"]),
                p3=_difference(primary.loc["P3"]),
                p3_word=_word(primary.loc["P3"]),
            )
        )
    else:
        selected = selected_trials(tables_dir)
        items.append(DETAIL_PENDING.format(done=trials_in(runs_root, selected), total=len(selected) * len(plan.SEEDS)))
    items.append(
        DETAILS[1].format(
            episodes=episodes,
            n=int(cd_default["n"]),
            cd_default=f"{_percent(cd_default['mean'])} [{100 * cd_default['ci_low']:.0f}, {100 * cd_default['ci_high']:.0f}]",
            paper_success=f"{paper.SUCCESS_RATE:.0%}",
            cd_default_word=claims.set_index("claim").loc["CD-MADDPG final success rate", "verdict"],
            single_default=_percent(_level(default, "ddpg_single", SUCCESS)["mean"]),
            consistent=int(claims["verdict"].isin(words.SAYS_CONSISTENT).sum()),
            claims=len(claims),
        )
    )
    items.append(
        DETAILS[2].format(
            tune=protocol.EPISODES,
            heldout=", ".join(f"{label(a)} {_percent(heldout[a]['selected'])} ({_percent(heldout[a]['today'])})" for a in order),
        )
    )
    pooled_csv = tables_dir / "tuned_ablations.csv"
    if pooled_csv.exists():
        pooled = pd.read_csv(pooled_csv).set_index("id")
        ablations = ablations_text(pooled)
        items.append(
            DETAILS[3].format(
                tune=protocol.EPISODES, n_ablation=int(pooled["n"].min()), ablations=ablations, bound=_bound_loo(tables_dir)
            )
        )
        tuned = _final(tables_dir, plan.NAME)
        items.append(
            DETAILS[4].format(
                tune=protocol.EPISODES,
                episodes=episodes,
                s1=_difference(pooled.loc["S1"]),
                s1_word=_word(pooled.loc["S1"]),
                ddpg_heldout=_percent(heldout["ddpg"]["selected"]),
                ddpg_tuned=_percent(_level(tuned, "ddpg", SUCCESS)["mean"]),
                c1=_difference(pooled.loc["C1"]),
                c1_word=_word(pooled.loc["C1"]),
                c1_direction=pooled.loc["C1", "direction"],
                c1_holm=pooled.loc["C1", "p_holm"],
                c1_fragile=_one_seed(tables_dir, "tuned_ablations", "C1"),
            )
        )
    return items


def ablations_text(pooled: pd.DataFrame) -> str:
    """A1-A4 with their named intervals, and their words: once for all where every one detects no difference."""
    rows = [pooled.loc[c.id] for c in ablation_plan.PRIMARY]
    shown = [f"{c.id} {ABLATION_WORDS[c.id]} {_difference(r, '')}" for c, r in zip(ablation_plan.PRIMARY, rows)]
    said = [words.difference_word(*_named(r)) for r in rows]
    if set(said) == {words.NO_DIFFERENCE}:
        detectable = ", ".join(f"{100 * r['detectable_t']:.0f}" for r in rows)
        return ", ".join(shown) + f": in each {words.NO_DIFFERENCE} (detectable {detectable})"
    return "; ".join(f"{text}: {_word(r)}" for text, r in zip(shown, rows))


def answer_sentences(tables_dir: Path, runs_root: Path) -> list[str]:
    """The plain answer, then the numbered details: what the reproducibility summary's results paragraph repeats."""
    return [plain_answer(tables_dir, runs_root), *details(tables_dir, runs_root)]


def answer_section(tables_dir: Path, runs_root: Path) -> str:
    """README's first screen: the plain answer, the figure of default against tuned training, the numbered details."""
    plain, *items = answer_sentences(tables_dir, runs_root)
    numbered = "".join(f"{i}. {item}\n" for i, item in enumerate(items, 1))
    return f"{plain}\n\n{FIGURE}\n\n{numbered}"


PREREGISTERED_TABLES = (
    (f"{plan.NAME}_primary", "`paper_tuned` P1-P3"),
    ("tuned_ablations", "the ablations at the tuning budget"),
    ("tuned_ablations_confirmation", "the ablations' confirmation on the new seeds alone"),
)
WORD_DIFFERENCE = "- {reading}, {id}: the pre-registered rule reads *{registered}*, the two-sided words *{word}* ({why})."
WHY = {
    "magnitude": "the rule is one-sided: it asks only that the whole bootstrap interval reach the paper's value",
    "direction": "Holm's adjusted permutation p and the 95% interval are different tests; the interval is the wider "
    "of the bootstrap and Welch's",
}


def word_differences_section(tables_dir: Path) -> str:
    """Every row of a pre-registered reading whose own rule's word (``magnitude`` against the paper's value, else the
    Holm-adjusted ``direction``) differs from the two-sided word of :mod:`.words` on its named interval."""
    lines = []
    for name, reading in PREREGISTERED_TABLES:
        if not (tables_dir / f"{name}.csv").exists():
            continue
        for _, row in pd.read_csv(tables_dir / f"{name}.csv", keep_default_na=False, na_values=[""]).iterrows():
            paper_value = None if pd.isna(row["paper"]) else float(row["paper"])
            if paper_value is not None and isinstance(row.get("magnitude"), str):
                rule, registered, word = "magnitude", row["magnitude"], words.difference_word(*_named(row), paper_value)
            else:
                rule, registered, word = "direction", row["direction"], words.difference_word(*_named(row))
            if registered != word:
                lines.append(
                    WORD_DIFFERENCE.format(reading=reading, id=row["id"], registered=registered, word=word, why=WHY[rule])
                )
    return "\n".join(lines or ["- none: every pre-registered word agrees with the two-sided one."]) + "\n"


def word_count(text: str) -> int:
    """Words as a reader counts them: whitespace-separated, with the Markdown emphasis and figure links left out."""
    return len([w for w in text.replace("**", "").split() if w.strip("*")])
