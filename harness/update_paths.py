"""The pre-registration of the learning comparison between the two update paths (``learner.update``), as data:
does the compiled step learn as the reference step does, where learning shows?

Committed before the first compiled run it reads. The reading (:mod:`harness.analysis.update_paths`) is written
from this module alone. Like :mod:`harness.protocol` it imports nothing of either wing.

- **Runs**: the selected MADDPG and CD-MADDPG of the tuning study on the held-out check's profile (3,000 episodes,
  50 evaluation targets), seeds 2000-2009, under ``compiled``: ``python -m harness heldout --algos maddpg,cd_maddpg
  --which selected --update compiled --seeds 2000-2009``, stored as ``<run>-compiled``; each against the committed
  reference run of the same configuration and seeds (``tune_test-maddpg-009``, ``tune_test-cd_maddpg-015``).
- **Contrasts**: per learner, compiled minus reference in (a) final success as the mean of the last 4 evaluations
  (one snapshot of 50 targets has a binomial SD of 4-7 points) and (b) converged minimum distance (the mean of the
  last 10% of training episodes; positive = compiled closer). Four contrasts.
- **Tests**: the 95% percentile bootstrap of the difference (each side's seeds resampled), Welch's interval, the
  exact two-sided permutation test, Holm over the four, and the difference 10 seeds per side detect with 80% power.
  Unpaired: the same seed gives the same targets and initial networks on both paths, but the paths' trajectories
  part within the first updates (float rounding), so the seeds are treated as independent draws.
- **Reading**: the two-sided words (:mod:`harness.analysis.words`) on the wider of the bootstrap and Welch
  intervals. "No difference detected" everywhere is what equal learning predicts, and is read with the detectable
  difference beside it, never as "equal"; a detected difference in either direction is reported as a finding
  about the compiled path and blocks its use for the protocol until explained.
"""

from __future__ import annotations

from . import protocol

PROFILE = protocol.TEST_PROFILE
SEEDS = tuple(range(2000, 2010))
RUNS = {"maddpg": "tune_test-maddpg-009", "cd_maddpg": "tune_test-cd_maddpg-015"}
"""Each learner's committed reference run; the compiled run is stored as ``<run>-compiled``."""
COMPILED_SUFFIX = "-compiled"
MEASURES = (("eval_last_4", "success", True), ("train_last_10pct", "min_horizontal_distance_m", False))
"""(source, metric, higher is better): success as the mean of the last 4 evaluations, converged distance."""
ALPHA = 0.05
