"""Shared fixtures: one loaded crusher per test session, seeded random states."""

from __future__ import annotations

import numpy as np
import pytest

import crusher_pin as cp


@pytest.fixture(scope="session")
def crusher() -> cp.Crusher:
    return cp.load()


@pytest.fixture(scope="session")
def params(crusher):
    return crusher.params


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def poses(crusher) -> np.ndarray:
    """500 seeded random poses across the workspace."""
    return crusher.sample_poses(500, np.random.default_rng(7))
