"""Fixtures; the helpers behind them are in ``_helpers.py`` (importable by tests)."""

import pytest
from _helpers import noisy_sphere, open_hemisphere


@pytest.fixture
def sphere():
    return noisy_sphere()


@pytest.fixture
def hemisphere():
    return open_hemisphere()
