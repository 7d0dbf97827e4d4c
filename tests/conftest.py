"""Fixtures shared by the tests; the graph helpers live in tests/support/graph.py."""

from support.graph import graph, pytest_runtest_makereport  # noqa: F401 (pytest finds them here)
