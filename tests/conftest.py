"""Shared fixtures: the packaged robot model, built once per session."""

import pytest

from rx200_opt import Robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot()
