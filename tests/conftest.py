"""Fixtures shared by the tests; the graph helpers live in tests/support/graph.py."""

import pytest
from support.graph import graph, pytest_runtest_makereport  # noqa: F401 (pytest finds them here)
from support.synthetic_library import brute_force_connections, synthetic_library


def pytest_collection_modifyitems(items) -> None:
    """Files with a slow or a graph test first, each file's tests kept in order: pytest-xdist
    hands files to its workers in this order (`make test`), so the long ones start first and the
    quick ones fill the gaps at the end instead of a colcon build running alone."""
    slow = {item.path for item in items
            if item.get_closest_marker('slow') or item.get_closest_marker('graph')}
    items.sort(key=lambda item: item.path not in slow)


@pytest.fixture(scope='session')
def library():
    """The synthetic kinematic test library; modules that need another one define their own."""
    return synthetic_library()


@pytest.fixture(scope='session')
def connections(library):
    """Brute-force eq. 1 connections of the `library` fixture."""
    return brute_force_connections(library)
