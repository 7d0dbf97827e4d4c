"""Run isolation: a free ROS_DOMAIN_ID held under a lock, discovery kept on this host.

Two graphs in one DDS domain talk to each other: a second `mi run` would record the first's
states. So `mi run`, `mi replay-planner` and the graph tests (tests/support/graph.py) each take
a domain id nobody else on this machine holds: an flock on `<TMPDIR>/mi-ros-domains/<id>.lock`,
held by the process for as long as its graph lives (the kernel drops it when the process dies,
however it dies; the children do not inherit the descriptor). A user who sets ROS_DOMAIN_ID
keeps it (no lease: that user chose the domain). Discovery stays on this host by default
(`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`; `subnet` for a graph spread over several hosts).

A run directory holds its domain id from the start (`ros_domain_id`) and its discovery range
(`ros_discovery`), so `mi topic list|echo --run DIR` attaches to a live run with both: a
process of the default (subnet) range beside a localhost graph was not always discovered.

No rclpy here: the ids are set in the environment that the process and its children start
ROS with.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mi_common.errors import MiError

DOMAIN_IDS = range(1, 102)  # 0 stays free for interactive use; 101 is Fast DDS' safe maximum
DISCOVERY_RANGES = {'localhost': 'LOCALHOST', 'subnet': 'SUBNET'}
DOMAIN_FILE = 'ros_domain_id'  # in a run directory: the domain id, one line
DISCOVERY_FILE = 'ros_discovery'  # in a run directory: its discovery range (DISCOVERY_RANGES key)


class DomainError(MiError):
    """No free domain id, or a run directory without a readable domain id."""


def lock_dir() -> Path:
    """Where the leases' lock files live (shared by every user of this machine's TMPDIR)."""
    return Path(os.environ.get('TMPDIR', '/tmp')) / 'mi-ros-domains'


class DomainLease:
    """Exclusive ROS domain id, held by an flock on a file until `release()`.

    A process' leases go round the ids (its first from its pid): one that leases again, as a
    pytest worker does per test, gets another domain than its last. A node SIGKILLed in a graph
    can leave Fast DDS shared-memory ports of its domain in a state that delays the next
    graph's discovery there.
    """

    _next_index: int | None = None  # this process' next id to try, an index into DOMAIN_IDS

    def __init__(self) -> None:
        directory = lock_dir()
        directory.mkdir(exist_ok=True)
        start = os.getpid() if DomainLease._next_index is None else DomainLease._next_index
        for offset in range(len(DOMAIN_IDS)):
            index = (start + offset) % len(DOMAIN_IDS)
            domain = DOMAIN_IDS[index]
            handle = open(directory / f'{domain}.lock', 'w')  # noqa: SIM115 (held while leased)
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            self.domain_id, self._handle = domain, handle
            DomainLease._next_index = index + 1
            return
        raise DomainError(f'every ROS domain id {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} is '
                          f'leased by another process (locks in {directory})')

    def release(self) -> None:
        self._handle.close()


@dataclass(frozen=True)
class RunDomain:
    """The domain a graph runs in: its id, whether leased here (False: the user's
    ROS_DOMAIN_ID) and the discovery range ('localhost' or 'subnet')."""

    domain_id: int
    leased: bool
    discovery: str

    def describe(self) -> str:
        how = 'a free one, leased' if self.leased else 'ROS_DOMAIN_ID of the environment'
        return f'ROS_DOMAIN_ID {self.domain_id} ({how}), discovery {self.discovery}'


@contextmanager
def run_domain(discovery: str = 'localhost',
               environ: MutableMapping[str, str] | None = None) -> Iterator[RunDomain]:
    """Set ROS_DOMAIN_ID (a leased free id unless already set) and
    ROS_AUTOMATIC_DISCOVERY_RANGE in `environ` (default: this process' environment, which its
    ROS context and children read) for the block; restore both and release the lease after."""
    if discovery not in DISCOVERY_RANGES:
        raise DomainError(f'discovery must be one of {", ".join(DISCOVERY_RANGES)}, '
                          f'got {discovery!r}')
    env = os.environ if environ is None else environ
    saved = {k: env.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    given = (saved['ROS_DOMAIN_ID'] or '').strip()
    lease = None
    if given:
        try:
            domain_id = int(given)
        except ValueError:
            raise DomainError(f'ROS_DOMAIN_ID={given!r} is not an integer') from None
    else:
        lease = DomainLease()
        domain_id = lease.domain_id
    try:
        env['ROS_DOMAIN_ID'] = str(domain_id)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DISCOVERY_RANGES[discovery]
        yield RunDomain(domain_id, lease is not None, discovery)
    finally:
        for key, value in saved.items():
            if value is None:
                env.pop(key, None)
            else:
                env[key] = value
        if lease is not None:
            lease.release()


def write_domain_file(run_dir: Path, domain_id: int, discovery: str | None = None) -> Path:
    """`<run_dir>/ros_domain_id` (and `ros_discovery` when given), written when the run
    starts."""
    path = Path(run_dir) / DOMAIN_FILE
    path.write_text(f'{domain_id}\n')
    if discovery is not None:
        (Path(run_dir) / DISCOVERY_FILE).write_text(f'{discovery}\n')
    return path


def _run_file(run_dir: Path, name: str) -> Path | None:
    """The file `name` of a run directory, given the directory or its bag/ directory; None
    when neither holds it."""
    run_dir = Path(run_dir)
    return next((path for path in (run_dir / name, run_dir.parent / name) if path.is_file()),
                None)


def read_domain_file(run_dir: Path) -> int:
    """The domain id of a run directory (or of its bag/ directory)."""
    path = _run_file(run_dir, DOMAIN_FILE)
    if path is None:
        raise DomainError(f'{Path(run_dir) / DOMAIN_FILE} not found: --run takes the directory '
                          f'of a `mi run` (it writes the file at start)')
    text = path.read_text().strip()
    try:
        return int(text)
    except ValueError:
        raise DomainError(f'{path}: not a domain id: {text!r}') from None


def attach(run_dir: Path, environ: MutableMapping[str, str] | None = None) -> int:
    """Set ROS_DOMAIN_ID of `environ` (default this process') to that of a run directory, and
    ROS_AUTOMATIC_DISCOVERY_RANGE to its discovery range where the directory names one."""
    domain_id = read_domain_file(run_dir)
    env = os.environ if environ is None else environ
    env['ROS_DOMAIN_ID'] = str(domain_id)
    path = _run_file(run_dir, DISCOVERY_FILE)
    if path is not None:
        discovery = path.read_text().strip()
        if discovery not in DISCOVERY_RANGES:
            raise DomainError(f'{path}: not a discovery range: {discovery!r}')
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DISCOVERY_RANGES[discovery]
    return domain_id
