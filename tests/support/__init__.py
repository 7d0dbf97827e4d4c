"""Shared helpers of the graph tests (see graph.py); importable as `support` from tests/."""
