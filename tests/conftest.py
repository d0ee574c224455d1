"""Fixtures shared by the test modules."""

from __future__ import annotations

import gymnasium as gym
import pytest


@pytest.fixture(scope="module")
def envs():
    """One env per (id, kwargs), built once for the module (a build takes about 0.5 s): envs(id, **kwargs)
    gives the unwrapped env."""
    cache = {}

    def get(env_id, **kwargs):
        key = (env_id, tuple(sorted(kwargs.items())))
        if key not in cache:
            cache[key] = gym.make(env_id, **kwargs).unwrapped
        return cache[key]

    return get


@pytest.fixture
def mujoco():
    """The mujoco module, or the test skipped: only the comparisons with MuJoCo use it."""
    return pytest.importorskip("mujoco", reason="mujoco is not installed (only this comparison uses it)")
