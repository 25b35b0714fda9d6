"""The pre-registration of the ablations at the tuning budget and of the held-out check at 10 seeds, as data: which
idea carries CD-MADDPG's gain (decoupling, curiosity-driven replay), measured where learning shows.

Committed before the first run it reads. paper_repro.md's section "Ablations at the tuning budget: pre-registration"
is generated from this module (:mod:`harness.analysis.ablations`) and a test keeps the two equal, so an edit made
after the runs shows as a change. Like :mod:`harness.protocol` and :mod:`harness.paper_tuned` it imports nothing of
either wing.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import protocol

PROFILE = protocol.TEST_PROFILE
"""Every run is on the held-out check's profile: the tuning budget (3,000 episodes), its 50 evaluation targets."""
NEW_SEEDS = (2005, 2006, 2007, 2008, 2009)
SEEDS = (*protocol.TEST_SEEDS, *NEW_SEEDS)
"""The held-out check grows from the committed 5 test seeds to 10; ``protocol.TEST_SEEDS`` and
``configs/tune_test.toml`` stay as committed (the new seeds are given on the command line, so every run keeps its
configuration and its name). The decision to add seeds was made after seeing the first 5: the 5 new seeds are also
read alone, as a confirmation, beside the pooled 10."""
PEER_SEEDS = SEEDS
"""The SB3 peers beside the selected DDPG-Single, on the same 10 seeds (3 are committed)."""
ARM_PREFIX = "ablation"
"""Arms are stored as ``ablation-<arm>``: a name that can never be taken for a held-out run (``tune_test-<algo>-NNN``)."""
PER_KNOBS = ("per_alpha", "per_beta_start", "per_beta_fraction", "forward_normalization")
"""What an arm that adds curiosity-driven replay takes from CD-MADDPG's selected configuration."""


@dataclass(frozen=True)
class Arm:
    """A parent's selected configuration with one thing changed."""

    name: str
    algo: str
    """The registry id that trains it."""
    parent: str
    """Whose selected configuration (knob values) it runs."""
    per_from: str | None
    """Whose selected :data:`PER_KNOBS` it adds, if any."""
    changes: str


ARMS = (
    Arm("cd_uniform", "maddpg", "cd_maddpg", None, "CD-MADDPG's selected configuration with uniform replay: curiosity removed"),
    Arm(
        "cd_td_per",
        "maddpg_td_per",
        "cd_maddpg",
        None,
        "CD-MADDPG's selected configuration with TD-error priorities: curiosity against standard PER",
    ),
    Arm(
        "maddpg_curious",
        "cd_maddpg",
        "maddpg",
        "cd_maddpg",
        "MADDPG's selected configuration plus curiosity-driven replay with CD-MADDPG's selected PER values: curiosity "
        "on a well-tuned MADDPG, the control for the search-space confound (CD-MADDPG's search had 17 knobs in 20 "
        "trials, MADDPG's 13)",
    ),
    Arm(
        "single_curious",
        "ddpg_single_cd_per",
        "ddpg_single",
        "cd_maddpg",
        "DDPG-Single's selected configuration plus curiosity-driven replay with the same PER values: curiosity "
        "without decoupling",
    ),
)


@dataclass(frozen=True)
class Contrast:
    """``better`` minus ``baseline`` on the 10 seeds, unpaired: a learner id means its selected configuration's
    held-out run, ``arm:<name>`` an arm."""

    id: str
    better: str
    baseline: str
    says: str
    caveat: str = ""


TWO_SELECTIONS = "it compares two different selected configurations, so more than one idea differs"
PRIMARY = (
    Contrast("A1", "cd_maddpg", "arm:cd_uniform", "curiosity against uniform replay, in CD-MADDPG's configuration"),
    Contrast("A2", "cd_maddpg", "arm:cd_td_per", "curiosity against TD-error PER, in CD-MADDPG's configuration"),
    Contrast("A3", "arm:maddpg_curious", "maddpg", "curiosity added to MADDPG's selected configuration"),
    Contrast("A4", "arm:single_curious", "ddpg_single", "curiosity added to DDPG-Single's selected configuration"),
)
SECONDARY = (
    Contrast("S1", "maddpg", "ddpg_single", "decoupling without curiosity", TWO_SELECTIONS),
    Contrast("S2", "cd_maddpg", "arm:single_curious", "decoupling with curiosity", TWO_SELECTIONS),
    Contrast("S3", "cd_maddpg", "ddpg_single", "the paper's row: both ideas at once", TWO_SELECTIONS),
)
CONFIRMATION = (
    Contrast("C1", "cd_maddpg", "maddpg", "the held-out CD-MADDPG minus MADDPG at 10 seeds", TWO_SELECTIONS),
    Contrast("C2", "cd_maddpg", "ddpg_single", "the held-out CD-MADDPG minus DDPG-Single at 10 seeds", TWO_SELECTIONS),
)
METRIC = "success"
"""Every contrast reads final evaluation success in points (the minimum horizontal distance is shown beside it)."""
ALPHA = 0.05
LEVEL = 0.95
HOLDS = (
    "'CD-MADDPG minus MADDPG still holds' means: at 10 seeds C1 has the direction the 5 committed seeds showed "
    "(negative) at Holm-adjusted p < 0.05 (Holm over C1 and C2); it is also read on the 5 new seeds alone, as a "
    "confirmation, with the same test."
)
