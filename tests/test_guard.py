"""The reproduction guard: today's code retrains the first episodes of committed trials bit for bit.

Every committed table rests on trials run by earlier commits. Retraining the start of one trial per learner
family (and the random floor) from its recorded config must give the committed episode rows exactly (wall time
aside): a change that moves any number fails here and must say so, and rerun what it invalidates. Bit-equality
holds per CPU kind (see :mod:`harness.run.guard`).
"""

import pytest

from harness.cpukind import cpu_kind
from harness.run.guard import GUARD_EPISODES, GUARDED, expected_prefix, retrain_prefix
from harness.store import RUNS_DIR


def _check(profile, algo, seed, group_with=()):
    expected = expected_prefix(profile, algo, seed)
    if expected is None:
        pytest.skip(f"no reference for CPU {cpu_kind()!r}: run `python -m harness guard --write` on it and commit the file")
    committed, source = expected
    retrained = retrain_prefix(RUNS_DIR / profile / algo / f"seed_{seed}", group_with=group_with)
    assert len(retrained) == len(committed) == GUARD_EPISODES
    assert algo == "random" or retrained["updates"].iloc[-1] > 0, "the prefix must reach the learner's first updates"
    differing = [c for c in committed.columns if c != "wall_time_s" and not retrained[c].equals(committed[c])]
    assert not differing, f"columns {differing} differ from {source} in the first {GUARD_EPISODES} episodes"


@pytest.mark.parametrize(("profile", "algo", "seed"), GUARDED, ids=[f"{p}-{a}-{s}" for p, a, s in GUARDED])
def test_todays_code_retrains_the_committed_episodes_bit_for_bit(profile, algo, seed):
    _check(profile, algo, seed)


LEARNERS = [
    pytest.param(*g, id=f"{g[0]}-{g[1]}-{g[2]}", marks=() if g[:2] == ("paper", "cd_maddpg") else pytest.mark.slow)
    for g in GUARDED
    if g[1] != "random"
]
"""Every learner's guarded trial in a group; the default suite keeps one (CD-MADDPG, the one with most to couple: its
forward model), the rest are slow: since each seed takes its own gradient step, only the stacked acting forward is
shared, and tests/test_group.py shows alone = stacked for every learner at small sizes."""


@pytest.mark.parametrize(("profile", "algo", "seed"), LEARNERS)
def test_a_seed_trained_in_a_group_of_three_retrains_its_committed_episodes(profile, algo, seed):
    """Seed stacking at the paper's network sizes: seed 0 trained beside seeds 1 and 2 (one stacked actor forward per
    step, each seed its own gradient step) gives its committed rows bit for bit."""
    _check(profile, algo, seed, group_with=(1, 2))
