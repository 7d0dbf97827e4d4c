"""Graph-test support: isolated ROS domains, node processes, DDS matching waits, a test node.

Use the `graph` fixture (exported by tests/conftest.py)::

    def test_something(graph, tmp_path):
        proc = graph.start(graph.mi('bag', 'record', str(tmp_path / 'b'), '--all'), 'recorder')
        graph.wait_for_subscribers('/state', 1)          # graph discovery, no blind sleeps
        sub = graph.collect('/state', AircraftState)     # raw=True for the CDR bytes
        graph.wait_for_match(sub)                        # matched in DDS: nothing delayed
        graph.spin_until(lambda: len(sub) >= 3, 10, 'three states')
        assert proc.stop() == 0                          # SIGINT, then SIGKILL after a timeout

- `graph.start(argv, name)` / `graph.run(argv, name, timeout)`: a process in the test's domain;
  argv from `graph.mi(...)` (the `mi` command line) or `graph.module('pkg.mod', ...)`.
  `proc.stdout()`, `proc.stderr()`, `proc.describe()` (tails of both, for assertion messages).
- `graph.node`: an rclpy node of the test process in the same domain (created on first use);
  `graph.spin_until(predicate, timeout, what)`, `graph.spin_for(seconds)` process its callbacks.
- `graph.wait_for_publishers/subscribers(topic, count)`: graph counts; `graph.wait_for_match(x)`
  with a test-side publisher or `collect()` result: matched in DDS itself (use before timing).
- `graph_session(log_dir)`: the same as a context manager, for module-scoped fixtures.

Each graph gets its own ROS_DOMAIN_ID, held through a lock file so parallel pytest runs on one
machine (other engineers' included) never share a domain: `mi_bringup.domains.DomainLease`,
the lease `mi run` and `mi replay-planner` take too. Child processes run in their own
session with stdout/stderr in `<tmp_path>/logs/<name>.out|.err` (shown when a test fails), get
SIGKILL if the test process dies (PR_SET_PDEATHSIG), and are all stopped at teardown. The venv's
bootstrapper re-execs the interpreter once at start; the pid stays the same.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from mi_bringup.domains import DomainLease

TESTS_DIR = Path(__file__).resolve().parents[1]
_PR_SET_PDEATHSIG = 1


def _child_setup() -> None:
    """In the child before exec: die with the parent (survives the bootstrapper's re-exec)."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


@dataclass
class NodeProcess:
    """A started OS process (its own process group) with its output captured in files."""

    name: str
    argv: list[str]
    popen: subprocess.Popen
    stdout_path: Path
    stderr_path: Path

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors='replace')

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors='replace')

    def wait(self, timeout: float) -> int:
        """Exit status; raises AssertionError (with the process' output) after `timeout` [s]."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self.name} still running after {timeout} s\n'
                                 f'{self.describe()}') from None

    def send_signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, sig)

    def stop(self, timeout: float = 10.0, sig: int = signal.SIGINT) -> int:
        """Send `sig` to the process group, SIGKILL after `timeout` [s]; return the status."""
        self.send_signal(sig)
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return self.popen.wait()

    def kill(self) -> None:
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    def describe(self) -> str:
        tail = '\n'.join
        return (f'--- {self.name} (pid {self.pid}, status {self.returncode}): '
                f'{" ".join(self.argv)}\n'
                f'stdout:\n{tail(self.stdout().splitlines()[-30:])}\n'
                f'stderr:\n{tail(self.stderr().splitlines()[-30:])}')


class Received(list):
    """(message, receive_ns) pairs of a test subscription, with the `subscription` itself."""

    subscription: object = None

    @property
    def topic_name(self) -> str:
        return self.subscription.topic_name

    def get_publisher_count(self) -> int:
        return self.subscription.get_publisher_count()


@dataclass
class Graph:
    """One test's ROS graph: a domain, the processes started in it and a lazy test-side node."""

    domain_id: int
    log_dir: Path
    processes: list[NodeProcess] = field(default_factory=list)
    _context: object = None
    _node: object = None
    _executor: object = None

    @property
    def env(self) -> dict[str, str]:
        """Environment of child processes: this domain, unbuffered output, tests/ importable."""
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id), PYTHONUNBUFFERED='1',
                   RCUTILS_LOGGING_BUFFERED_STREAM='0')
        env['PYTHONPATH'] = os.pathsep.join(
            [str(TESTS_DIR)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
        return env

    @staticmethod
    def mi(*args: str) -> list[str]:
        """argv of the `mi` command line, run by this interpreter."""
        return [sys.executable, '-m', 'mi_bringup.cli', *args]

    @staticmethod
    def module(name: str, *args: str) -> list[str]:
        """argv of `python -m name args` (e.g. a node module or `support.publisher`)."""
        return [sys.executable, '-m', name, *args]

    def start(self, argv: Sequence[str], name: str) -> NodeProcess:
        """Start a process in this graph's domain; it is stopped at teardown at the latest."""
        if any(p.name == name for p in self.processes):
            raise ValueError(f'a process named {name!r} was already started')
        self.log_dir.mkdir(parents=True, exist_ok=True)
        out, err = self.log_dir / f'{name}.out', self.log_dir / f'{name}.err'
        with open(out, 'wb') as stdout, open(err, 'wb') as stderr:
            popen = subprocess.Popen(list(argv), stdin=subprocess.DEVNULL, stdout=stdout,
                                     stderr=stderr, env=self.env, start_new_session=True,
                                     preexec_fn=_child_setup)
        process = NodeProcess(name, list(argv), popen, out, err)
        self.processes.append(process)
        return process

    def run(self, argv: Sequence[str], name: str, timeout: float = 60.0) -> NodeProcess:
        """Start a process and wait for it to exit (AssertionError after `timeout` [s])."""
        process = self.start(argv, name)
        process.wait(timeout)
        return process

    @property
    def node(self):
        """An rclpy node of the test process in this graph's domain (created on first use)."""
        if self._node is None:
            import rclpy
            from rclpy.executors import SingleThreadedExecutor

            self._context = rclpy.Context()
            rclpy.init(context=self._context, domain_id=self.domain_id)
            self._node = rclpy.create_node('mi_test', context=self._context)
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        return self._node

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin the test node until `predicate()`; AssertionError naming `what` on timeout."""
        self.node  # noqa: B018 (creates the node and executor)
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}\n'
                                     + '\n'.join(p.describe() for p in self.processes))
            self._executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for `seconds` (for collecting, never to wait for discovery)."""
        self.node  # noqa: B018 (creates the node and executor)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._executor.spin_once(timeout_sec=min(0.01, max(end - time.monotonic(), 0)))

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        """Wait until `topic` has at least `count` publishers matched in the graph."""
        self.spin_until(lambda: self.node.count_publishers(topic) >= count, timeout,
                        f'{count} publisher(s) on {topic}')

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        """Wait until `topic` has at least `count` subscribers in the graph."""
        self.spin_until(lambda: self.node.count_subscribers(topic) >= count, timeout,
                        f'{count} subscriber(s) on {topic}')

    def wait_for_match(self, endpoint, count: int = 1, timeout: float = 15.0) -> None:
        """Wait until a test-side publisher or subscription is matched in DDS itself.

        Stronger than the graph counts: a subscription matched here receives the very first
        message of the matched publisher without a retransmission delay.
        """
        matched = (endpoint.get_publisher_count if hasattr(endpoint, 'get_publisher_count')
                   else endpoint.get_subscription_count)
        self.spin_until(lambda: matched() >= count, timeout,
                        f'{count} match(es) on {endpoint.topic_name}')

    def collect(self, topic: str, msg_class: type, qos=None, raw: bool = False) -> Received:
        """Subscribe the test node; returns a list that fills with (message, receive_ns) pairs.

        raw=True delivers the CDR bytes; receive_ns is rmw's receive time (system clock).
        Default QoS: reliable, volatile, depth 1000. Pass the result to `wait_for_match`.
        """
        from rclpy.qos import QoSProfile

        received = Received()
        received.subscription = self.node.create_subscription(
            msg_class, topic, lambda msg, info: received.append((msg, info['received_timestamp'])),
            qos or QoSProfile(depth=1000), raw=raw)
        return received

    def close(self) -> None:
        """Stop every process (SIGINT, then SIGKILL) and shut the test node down."""
        for process in reversed(self.processes):
            process.stop(timeout=5.0)
        if self._node is not None:
            self._executor.shutdown()
            self._node.destroy_node()
            self._context.try_shutdown()
            self._node = None


@contextmanager
def graph_session(log_dir: Path) -> Iterator[Graph]:
    """A Graph in a domain of its own, closed on exit (for module-scoped fixtures)."""
    lease = DomainLease()
    graph = Graph(lease.domain_id, log_dir)
    try:
        yield graph
    finally:
        graph.close()
        lease.release()


@pytest.fixture
def graph(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Graph]:
    """A Graph for one test; on failure the processes' output is printed."""
    with graph_session(tmp_path / 'logs') as session:
        yield session
        report = getattr(request.node, 'rep_call', None)
        if report is not None and report.failed:
            for process in session.processes:
                print(process.describe())


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    """Keep each phase's report on the item, so the fixture knows whether the test failed."""
    report = yield
    setattr(item, f'rep_{report.when}', report)
    return report
