"""Shared fixtures: the default system is built once per test session."""

from __future__ import annotations

import pytest

from bimanual.system import BimanualSystem


@pytest.fixture(scope="session")
def system() -> BimanualSystem:
    return BimanualSystem.default()
