"""paper_repro.md's reproducibility summary, in the ML Reproducibility Challenge's form: its two generated parts (the
compute behind the results, and the results paragraph); its scope, methodology, what was easy and difficult, and the
communication with the authors are plain text in the document, as they do not change with the results."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import paper_budget, paper_tuned, protocol, tuned_ablations
from ..costs import trial_cost_s
from ..store import load_meta
from .answer import answer_sentences

COMPUTE = (
    "Everything ran on CPUs, one core per trial, no GPU (each trial's `meta.json` names its CPU kind): the {trials} "
    "committed trials took {hours:,.0f} core-hours ({parts}), and the tuning study's {study_trials} trials "
    "{study_hours:,.0f} more."
)
PART = "{name} {hours:,.1f}"
FAMILIES = (
    (paper_budget.NAME, "the paper-budget protocol's reading seeds"),
    ("td3_single_check", "the TD3-Single check"),
    (paper_tuned.NAME, "`paper_tuned`"),
    (protocol.TEST_PROFILE, "the held-out check"),
    (tuned_ablations.ARM_PREFIX, "the ablations at the tuning budget"),
    (paper_tuned.BASE_PROFILE, "the default `paper` sweep"),
    ("", "the smaller profiles"),
)
"""How the store's runs are grouped in the compute sentence: the first name prefix a run's name starts with."""
RESULTS = (
    "{sentences} Every number with its intervals and tests is in the sections below; where ours and the paper's "
    "disagree we say so, and no setting was tuned toward the paper's numbers."
)


CALIBRATION = "the calibration on panda-gym"


def compute_section(runs_root: Path, tables_dir: Path, calibration_root: Path) -> str:
    """Core-hours of the committed trials (a stacked group's time shared by its seeds), by family of runs, the
    calibration's among them, and of the tuning study's trials (its table)."""
    hours = dict.fromkeys([*(name for _, name in FAMILIES), CALIBRATION], 0.0)
    trials = 0
    for root in (Path(runs_root), Path(calibration_root)):
        for run in sorted(p.name for p in root.iterdir() if p.is_dir() and any(p.glob("*/seed_*/manifest.json"))):
            meta = load_meta(root, run)
            family = (
                CALIBRATION if root == Path(calibration_root) else next(n for prefix, n in FAMILIES if run.startswith(prefix))
            )
            hours[family] += float(trial_cost_s(meta).sum()) / 3600
            trials += len(meta)
    study = pd.read_csv(tables_dir / "tuning_trials.csv")
    parts = ", ".join(PART.format(name=name, hours=h) for name, h in hours.items() if h > 0)
    return (
        COMPUTE.format(
            trials=trials,
            hours=sum(hours.values()),
            parts=parts,
            study_trials=len(study),
            study_hours=float(study["core_hours"].sum()),
        )
        + "\n"
    )


def results_section(tables_dir: Path, runs_root: Path) -> str:
    """One paragraph: README's four answer sentences (default settings, tuned on held-out seeds, tuned at the paper's
    budget, which idea carries the gain), with a pointer to the intervals and tests."""
    return RESULTS.format(sentences=" ".join(answer_sentences(tables_dir, runs_root))) + "\n"
