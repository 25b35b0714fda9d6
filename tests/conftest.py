"""Shared fixtures: one kinematic env per test module (building an env costs tens of milliseconds)."""

import numpy as np
import pytest
import torch

torch.set_num_threads(1)  # as in the harness's workers: tiny ops get slower, not faster, with more threads

from envs import EnvConfig, UR5SuctionEnv  # noqa: E402 - after the thread setting


@pytest.fixture(scope="module")
def env():
    environment = UR5SuctionEnv(EnvConfig())
    yield environment
    environment.close()


@pytest.fixture(scope="session")
def small_store(tmp_path_factory):
    """Two complete ddpg_single trials of one configuration, in the store's layout: built once, changed by no test
    (a test that damages a store damages a copy: ``copy``)."""
    from harness_helpers import tiny_config

    from harness.run.sweep import plan, run_sweep

    root = tmp_path_factory.mktemp("store")
    config = tiny_config("train.episodes=4")
    assert run_sweep(config, plan(config, ["ddpg_single"], [0, 1], root), jobs=1, show_progress=False).ok
    return root


@pytest.fixture
def copy(small_store, tmp_path):
    """A copy of ``small_store`` a test may damage, and its ddpg_single seed 0 folder."""
    from harness_helpers import copied_store

    return copied_store(small_store, tmp_path)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def pytest_terminal_summary(terminalreporter):
    """One visible line when the reproduction guard has no reference for this CPU kind (its tests then skip)."""
    from harness.cpukind import cpu_kind
    from harness.run.guard import GUARDED, expected_prefix

    if any(expected_prefix(*guarded) is None for guarded in GUARDED):
        terminalreporter.write_line(
            f"reproduction guard: no reference for this CPU ({cpu_kind()!r}), its tests skipped: record one with "
            "`.venv/bin/python -m harness guard --write` and commit results/reference/reproduction_guard.parquet",
            yellow=True,
            bold=True,
        )
