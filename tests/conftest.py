"""Shared fixtures: trained module sets, trained once per test session."""

import pytest

from modarb.modules import train_modules


@pytest.fixture(scope="session")
def modules9():
    """The thesis's three classes trained at the defaults on the 9 x 9 world."""
    return train_modules()


@pytest.fixture(scope="session")
def modules5():
    """A small, quickly trained set on a 5 x 5 world."""
    return train_modules(size=5, episodes=5)


@pytest.fixture(scope="session")
def modules9_w(modules9):
    """modules9 with W-learning's W learned in the task (for the w-learning arbitrator)."""
    from modarb.engine.intask import InTaskConfig, learn_w

    return learn_w(modules9, InTaskConfig(episodes=300, seed=0)).modules
