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
