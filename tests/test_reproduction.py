"""The reproduction guard: today's code retrains the first episodes of committed trials bit for bit.

Every committed table rests on trials run by earlier commits. Retraining the start of one trial per learner
family (and the random floor) from its recorded config must give the committed episode rows exactly (wall time
aside): a change that moves any number fails here and must say so, and rerun what it invalidates. Bit-equality
holds per CPU kind (see :mod:`harness.run.guard`).
"""

import pytest

from harness.run.guard import GUARD_EPISODES, GUARDED, expected_prefix, retrain_prefix
from harness.run.provenance import cpu_model
from harness.store import RUNS_DIR


@pytest.mark.parametrize(("profile", "algo", "seed"), GUARDED, ids=[f"{p}-{a}-{s}" for p, a, s in GUARDED])
def test_todays_code_retrains_the_committed_episodes_bit_for_bit(profile, algo, seed):
    expected = expected_prefix(profile, algo, seed)
    if expected is None:
        pytest.skip(f"no reference for CPU {cpu_model()!r}: run `python -m harness guard --write` on it and commit the file")
    committed, source = expected
    retrained = retrain_prefix(RUNS_DIR / profile / algo / f"seed_{seed}")
    assert len(retrained) == len(committed) == GUARD_EPISODES
    assert algo == "random" or retrained["updates"].iloc[-1] > 0, "the prefix must reach the learner's first updates"
    differing = [c for c in committed.columns if c != "wall_time_s" and not retrained[c].equals(committed[c])]
    assert not differing, f"columns {differing} differ from {source} in the first {GUARD_EPISODES} episodes"
