"""Fixtures shared by the tests; the graph helpers live in tests/support/graph.py."""

import pytest
from support.graph import graph, pytest_runtest_makereport  # noqa: F401 (pytest finds them here)
from support.synthetic_library import brute_force_connections, synthetic_library


def pytest_collection_modifyitems(items) -> None:
    """Files with a slow or a graph test first, each file's tests kept in order, and an
    `xdist_group` per file, one for all the files with a graph test: under `--dist loadgroup`
    (`make test`) pytest-xdist hands groups to its workers in this order, so one worker flies
    the graphs one after another (never two graphs at once on the 2 cores), the long files start
    first and the quick ones fill the gaps at the end."""
    slow = {item.path for item in items
            if item.get_closest_marker('slow') or item.get_closest_marker('graph')}
    items.sort(key=lambda item: item.path not in slow)
    graph_files = {item.path for item in items if item.get_closest_marker('graph')}
    for item in items:
        group = 'graph' if item.path in graph_files else item.path.name
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope='session')
def library():
    """The synthetic kinematic test library; modules that need another one define their own."""
    return synthetic_library()


@pytest.fixture(scope='session')
def connections(library):
    """Brute-force eq. 1 connections of the `library` fixture."""
    return brute_force_connections(library)
