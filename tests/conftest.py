"""Fixtures shared by the tests; the graph helpers live in tests/support/graph.py."""

import pytest
from support.graph import graph, pytest_runtest_makereport  # noqa: F401 (pytest finds them here)
from support.synthetic_library import brute_force_connections, synthetic_library


@pytest.fixture(scope='session')
def library():
    """The synthetic kinematic test library; modules that need another one define their own."""
    return synthetic_library()


@pytest.fixture(scope='session')
def connections(library):
    """Brute-force eq. 1 connections of the `library` fixture."""
    return brute_force_connections(library)
