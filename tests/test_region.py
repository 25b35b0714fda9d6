"""Target sampling: reachable by default (decided by IK), the literal box as an option, empty regions refused."""

import numpy as np
import pytest

from envs import UR5SuctionEnv
from envs.kinematics import solve_downward_ik


def _goal(env, xy):
    return np.array([xy[0], xy[1], env.config.target_height_m + env.config.goal_height_m])


def test_reachable_region_is_an_annulus_inside_the_box(env):
    region = env.region
    assert 0.15 < region.r_min < 0.3 < 0.8 < region.r_max < 1.0  # the UR5 reaches about 0.85-0.9 m
    assert 0.0 < region.unreachable_fraction() < 0.5


def test_drawn_targets_are_reachable_by_ik_and_collision_free(env):
    home = env.home_q
    for seed in range(40):
        env.reset(seed=seed)
        xy = env.target[:2]
        assert env.region.contains(xy)
        assert np.all(xy >= 0.2) and np.all(xy <= 0.8)
        ik = solve_downward_ik(_goal(env, xy), home, env.config.cup_length_m, iterations=400)
        assert ik.converged
        assert not env._collides_at(ik.q)


def test_targets_beyond_the_outer_radius_are_unreachable(env):
    heading = np.radians(45.0)
    for r in (env.region.r_max + env.config.reach_margin_m + 0.02, 1.0, 1.1):
        xy = r * np.array([np.cos(heading), np.sin(heading)])
        ik = solve_downward_ik(_goal(env, xy), env.home_q, env.config.cup_length_m, iterations=400)
        assert not ik.converged
        assert not env.region.contains(xy)


def test_literal_box_option_draws_unreachable_corners_too():
    box_env = UR5SuctionEnv(target_sampling="box")
    radii = []
    for seed in range(300):
        box_env.reset(seed=seed)
        radii.append(np.hypot(*box_env.target[:2]))
    box_env.close()
    assert max(radii) > box_env.region.r_max  # some corners lie beyond reach
    fraction_beyond = np.mean(np.array(radii) > box_env.region.r_max)
    assert fraction_beyond == pytest.approx(box_env.region.unreachable_fraction(), abs=0.06)


def test_unreachable_fraction_matches_monte_carlo(env, rng):
    xy = rng.uniform(0.2, 0.8, size=(200_000, 2))
    r = np.hypot(xy[:, 0], xy[:, 1])
    mc = np.mean((r < env.region.r_min) | (r > env.region.r_max))
    assert env.region.unreachable_fraction() == pytest.approx(mc, abs=0.005)


def test_sampling_is_uniform_over_the_region(env):
    draws = np.array([env.region.sample(np.random.default_rng(s)) for s in range(2000)])
    # The two halves of the box split by the diagonal are mirror images: each holds about half the draws.
    above = np.mean(draws[:, 1] > draws[:, 0])
    assert abs(above - 0.5) < 0.05


def test_a_box_out_of_reach_is_refused_at_build():
    with pytest.raises(ValueError, match="no reachable part"):
        UR5SuctionEnv(target_xy_low=(1.5, 1.5), target_xy_high=(2.0, 2.0))
