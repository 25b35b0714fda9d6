"""The ablations at the tuning budget and the held-out check at 10 seeds, read by the rule :mod:`harness.tuned_ablations`
pre-registered: its generated text. Pure data over files: no torch, no simulator.
"""

from __future__ import annotations

from .. import protocol
from .. import tuned_ablations as plan
from ..cast import label

PREREGISTRATION = """\
Committed before the first run it reads, and generated from `harness/tuned_ablations.py` (a test keeps the two \
equal). Profile `{profile}` (the tuning budget, {episodes:,} episodes; its {targets} evaluation targets).

- **Held-out check to 10 seeds**: seeds {new_first}-{new_last} for today's and the selected configuration of each of \
the four learners, each run under the name and configuration of its committed run (`python -m harness heldout \
--algos ... --which both --seeds {new_first}-{new_last}`), so the pooled table reads seeds {first}-{last}; the SB3 \
peers beside the selected DDPG-Single on the same 10 seeds. The decision to add seeds was made after seeing the \
first 5: the 5 new seeds are also read alone, as a confirmation, beside the pooled 10.
- **Arms**, each a parent's selected configuration with one thing changed, seeds {first}-{last}, stored as \
`{prefix}-<arm>` (a name that can never be taken for a held-out run):
{arms}
- **Primary contrasts** (final evaluation success, in points; Holm's correction over the four):
{primary}
- **Secondary contrasts**, from runs that exist (not corrected; each says when it compares two selections):
{secondary}
- **Confirmation** of the held-out reading (Holm over the two):
{confirmation}
  {holds}
- **Tests**, for every contrast: the difference of the means over seeds with its {level:.0%} percentile bootstrap \
interval (each side's seeds resampled), the exact two-sided permutation p-value of the difference in means, Welch's \
t interval, and the difference these seeds would flag at p < {alpha} with 80% power (Welch t quantiles). A \
direction is read only where the Holm-adjusted p < {alpha}; otherwise "no difference detected".
- **Tables**: a generated table "which idea carries the gain, at the tuning budget" becomes the headline ablation; \
`quick`'s stays as the 1,000-episode reading, labelled so.
"""


def _side(key: str) -> str:
    """A contrast's side in words: a learner's selected configuration, or an arm."""
    if key.startswith("arm:"):
        return f"arm `{key.removeprefix('arm:')}`"
    return f"{label(key)} (selected)"


def _contrasts(contrasts: tuple[plan.Contrast, ...]) -> str:
    return "\n".join(
        f"  - **{c.id}** {_side(c.better)} minus {_side(c.baseline)}: {c.says}" + (f"; {c.caveat}." if c.caveat else ".")
        for c in contrasts
    )


def preregistration_section() -> str:
    """The pre-registration, generated from :mod:`harness.tuned_ablations`."""
    knobs = ", ".join(f"`{k}`" for k in plan.PER_KNOBS)
    arms = "\n".join(
        f"  - `{arm.name}` (trains `{arm.algo}` with {label(arm.parent)}'s selected knob values"
        + (f", {knobs} from {label(arm.per_from)}'s" if arm.per_from else "")
        + f"): {arm.changes}."
        for arm in plan.ARMS
    )
    return PREREGISTRATION.format(
        profile=plan.PROFILE,
        episodes=protocol.EPISODES,
        targets=protocol.TEST_TARGETS,
        new_first=plan.NEW_SEEDS[0],
        new_last=plan.NEW_SEEDS[-1],
        first=plan.SEEDS[0],
        last=plan.SEEDS[-1],
        prefix=plan.ARM_PREFIX,
        arms=arms,
        primary=_contrasts(plan.PRIMARY),
        secondary=_contrasts(plan.SECONDARY),
        confirmation=_contrasts(plan.CONFIRMATION),
        holds=plan.HOLDS,
        level=plan.LEVEL,
        alpha=plan.ALPHA,
    )
