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


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
