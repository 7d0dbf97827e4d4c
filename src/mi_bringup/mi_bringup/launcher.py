"""The project's process launcher: the graph's nodes as separate OS processes, no ROS launch.

Where `ros2 launch` is absent (the pip environment) this starts the nodes of
`mi_bringup.graph_nodes.GRAPH_NODES` with the same parameter YAML as `launch/graph.launch.py`::

    <exe> --ros-args --params-file graph.yaml -r __node:=<name> [-p param:=value ...]

Each child runs in its own session and process group with stdout and stderr in
`<log_dir>/<key>.log`, and gets SIGKILL from the kernel when the thread that started it dies
(PR_SET_PDEATHSIG, kept across exec), so even a SIGKILLed launcher leaves no orphans. `stop()`
sends SIGINT (or the given signal) to every group, waits `stop_timeout`, then SIGKILLs the rest.
A child that exits before `stop()` is an early exit: it is reported with its status and the last
lines of its log and, by the `on_exit` policy, the rest are stopped ('stop') or left ('continue'),
or, as launch_ros's `respawn` / `respawn_delay`, it is started again ('respawn'): a process whose
spec allows it (`ProcessSpec.respawn`; the graph's nodes do, graph_nodes.GRAPH_NODES) with the
same argv, `respawn_delay` [s] after its exit, at most `max_respawns` times (then it is an early
exit as under 'stop'). Each respawn goes to `on_event` and `respawns`; the log file goes on.

From Python (the caller's own condition in between)::

    launch = GraphLaunch(nodes=('fdm', 'sensor'), overrides=('fdm.pacing=lockstep',))
    with Launcher(graph_processes(launch), log_dir, env=env) as graph:
        crossed = graph.wait_until(my_condition, timeout=120.0)  # NodeExitedError if one dies
    # leaving the block stops every child (SIGINT, SIGKILL after stop_timeout)

No rclpy here: the launcher only manages processes.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from mi_bringup.graph_nodes import (
    GRAPH_NODES,
    LaunchError,
    default_params_file,
    find_executable,
    graph_node,
)

ON_EXIT_POLICIES = ('stop', 'continue', 'respawn')
MAX_RESPAWNS = 3  # per process, under on_exit 'respawn'
_PR_SET_PDEATHSIG = 1
_POLL_INTERVAL = 0.02  # [s] while waiting for children to exit


class NodeExitedError(LaunchError):
    """A started process ended before it was asked to stop."""


@dataclass(frozen=True)
class ProcessSpec:
    """One process to start: a name (its log is `<name>.log`), its argv, and whether it is
    started again after an early exit under the launcher's 'respawn' policy, after
    `respawn_delay` [s] wall."""

    name: str
    argv: tuple[str, ...]
    respawn: bool = False
    respawn_delay: float = 0.0


@dataclass(frozen=True)
class ChildExit:
    """How a child ended: status (negative = killed by that signal), whether early, log tail."""

    name: str
    pid: int
    returncode: int
    early: bool          # exited before stop() was asked
    killed: bool         # needed SIGKILL after the stop timeout
    log_path: Path
    log_tail: tuple[str, ...]
    respawning: bool = False  # an early exit that the 'respawn' policy starts again

    def describe(self) -> str:
        """One line, e.g. `fdm (pid 123) exited early with status 2`."""
        how = (f'ended by signal {signal.Signals(-self.returncode).name}'
               if self.returncode < 0 else f'status {self.returncode}')
        when = 'exited early with' if self.early else 'stopped,'
        if self.early and self.returncode < 0:
            when = 'exited early,'
        if self.killed:
            how = 'killed (SIGKILL) after the stop timeout'
        return f'{self.name} (pid {self.pid}) {when} {how}'

    @property
    def failed(self) -> bool:
        """An early exit that ends the graph (not one the launcher respawns)."""
        return self.early and not self.respawning


@dataclass(frozen=True)
class Respawn:
    """A process started again: which, its old and new pid, the how-many-th time."""

    name: str
    old_pid: int
    pid: int
    count: int
    exit: ChildExit

    def describe(self, max_respawns: int) -> str:
        return (f'respawned {self.name} (pid {self.old_pid} -> {self.pid}, {self.count} of '
                f'{max_respawns}) after it {self.exit.describe().split(") ", 1)[1]}')


@dataclass(frozen=True)
class GraphLaunch:
    """What `graph_processes` starts: node keys, parameter file, `node.param=value` overrides."""

    nodes: tuple[str, ...] = tuple(n.key for n in GRAPH_NODES)
    params_file: str = ''                 # '' = the installed config/graph.yaml
    overrides: tuple[str, ...] = ()       # e.g. 'fdm.rate_hz=50.0'


def _die_with_parent(parent_pid: int) -> None:
    """In the child before exec: SIGKILL when the parent dies; exit if it already has. Also
    the stop signals back at their defaults: a launcher started in the background by a shell
    (`&`, nohup) has SIGINT ignored, and an ignored signal stays ignored across exec."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    libc.signal.argtypes = (ctypes.c_int, ctypes.c_void_p)
    for stop_signal in (signal.SIGINT, signal.SIGTERM):
        libc.signal(stop_signal, None)  # SIG_DFL (async-signal-safe, any thread)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _tail(path: Path, lines: int) -> tuple[str, ...]:
    try:
        with open(path, 'rb') as handle:
            handle.seek(max(0, os.path.getsize(path) - 64 * lines * 4))
            text = handle.read().decode(errors='replace')
    except OSError:
        return ()
    return tuple(text.splitlines()[-lines:])


@dataclass
class Child:
    """A started child process (the latest process of its spec)."""

    name: str
    argv: tuple[str, ...]
    popen: subprocess.Popen
    log_path: Path
    exit: ChildExit | None = None
    spec: ProcessSpec | None = None
    respawns: int = 0                 # times started again
    respawn_at: float | None = None   # [s] monotonic: due to be started again

    @property
    def pid(self) -> int:
        return self.popen.pid

    def has_exited(self) -> bool:
        """True once the process has ended (it is not reaped here, so its pid stays reserved)."""
        if self.exit is not None:
            return True
        try:
            info = os.waitid(os.P_PID, self.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        except ChildProcessError:
            return True
        return info is not None


@dataclass
class Launcher:
    """Starts processes, watches them, stops them; a context manager (start on enter, stop on
    exit).

    Call `start()` from a thread that lives as long as the graph (normally the main thread):
    the children's parent-death signal fires when that thread ends.
    """

    processes: Sequence[ProcessSpec]
    log_dir: Path
    env: Mapping[str, str] | None = None   # children's environment (default: this process')
    on_exit: str = 'stop'                  # on an early exit: 'stop', 'continue', 'respawn'
    stop_timeout: float = 5.0              # [s] from the stop signal to SIGKILL
    log_tail_lines: int = 15
    max_respawns: int = MAX_RESPAWNS       # per process, under 'respawn'
    on_event: Callable[[str], None] | None = None  # one line per respawn
    children: list[Child] = field(default_factory=list, init=False)
    stopping: bool = field(default=False, init=False)
    respawned: list[Respawn] = field(default_factory=list, init=False)
    _child_env: dict = field(default_factory=dict, init=False, repr=False)
    _failed_respawn: ChildExit | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.on_exit not in ON_EXIT_POLICIES:
            raise LaunchError(f'on_exit must be one of {ON_EXIT_POLICIES}, got {self.on_exit!r}')
        if self.max_respawns < 0:
            raise LaunchError(f'max_respawns must be >= 0, got {self.max_respawns}')
        if not (math.isfinite(self.stop_timeout) and self.stop_timeout >= 0):
            raise LaunchError(f'stop_timeout must be >= 0 s, got {self.stop_timeout}')
        names = [p.name for p in self.processes]
        if len(set(names)) != len(names):
            raise LaunchError(f'process names must be unique, got {names}')
        self.log_dir = Path(self.log_dir)

    def __enter__(self) -> Launcher:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def start(self) -> None:
        """Start every process in order; on a failure to exec, stop those already started."""
        if self.children:
            raise LaunchError('this launcher has already started its processes')
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ if self.env is None else self.env)
        env.setdefault('PYTHONUNBUFFERED', '1')            # log lines reach the file at once
        env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
        env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
        env.setdefault('ROS_LOG_DIR', str(self.log_dir / 'ros'))
        self._child_env = env
        for spec in self.processes:
            log_path = self.log_dir / f'{spec.name}.log'
            try:
                popen = self._popen(spec, log_path, 'wb')
            except LaunchError:
                self.stop()
                raise
            self.children.append(Child(spec.name, spec.argv, popen, log_path, spec=spec))

    def _popen(self, spec: ProcessSpec, log_path: Path, mode: str) -> subprocess.Popen:
        parent = os.getpid()
        try:
            with open(log_path, mode) as log:
                return subprocess.Popen(
                    list(spec.argv), stdin=subprocess.DEVNULL, stdout=log,
                    stderr=subprocess.STDOUT, env=self._child_env, start_new_session=True,
                    preexec_fn=lambda: _die_with_parent(parent))
        except OSError as error:
            raise LaunchError(f'cannot start {spec.name} ({spec.argv[0]}): '
                              f'{error.strerror or error}') from None

    @property
    def respawn_pending(self) -> bool:
        """A child has exited and is due to be started again."""
        return any(c.respawn_at is not None for c in self.children)

    def respawn_counts(self) -> dict[str, int]:
        """Times each process was started again."""
        return {c.name: c.respawns for c in self.children}

    def _respawn_due(self) -> None:
        now = time.monotonic()
        for child in self.children:
            if child.respawn_at is None or child.respawn_at > now or self.stopping:
                continue
            old = child.exit
            with open(child.log_path, 'ab') as log:
                log.write(f'--- mi launcher: {child.name} started again ({child.respawns + 1} '
                          f'of {self.max_respawns}) after it '
                          f'{old.describe().split(") ", 1)[1]} ---\n'.encode())
            try:
                child.popen = self._popen(child.spec, child.log_path, 'ab')
            except LaunchError as error:
                # cannot start it again: an early exit of the graph after all
                child.respawn_at = None
                child.exit = dataclasses.replace(old, respawning=False,
                                                 log_tail=(*old.log_tail, str(error)))
                self._failed_respawn = child.exit
                continue
            child.respawns += 1
            child.respawn_at = None
            child.exit = None
            event = Respawn(child.name, old.pid, child.pid, child.respawns, old)
            self.respawned.append(event)
            if self.on_event is not None:
                self.on_event(event.describe(self.max_respawns))

    @property
    def alive(self) -> list[Child]:
        """Children that have not ended yet."""
        return [c for c in self.children if not c.has_exited()]

    @property
    def exits(self) -> list[ChildExit]:
        """How the ended children ended, in start order."""
        return [c.exit for c in self.children if c.exit is not None]

    def poll(self) -> list[ChildExit]:
        """Collect children that ended since the last call; apply the policy to early exits
        (and start again those whose respawn is due)."""
        self._failed_respawn = None
        self._respawn_due()
        new = [self._reap(c, killed=False) for c in self.children
               if c.exit is None and c.has_exited()]
        if self._failed_respawn is not None:
            new.append(self._failed_respawn)
        if any(e.failed for e in new) and self.on_exit in ('stop', 'respawn'):
            new += self.stop()
        return new

    def wait_until(self, condition: Callable[[], bool], timeout: float,
                   interval: float = 0.05) -> bool:
        """Call `condition()` every `interval` [s] until it is true (True) or `timeout` [s]
        passed (False); NodeExitedError (status and log tail) if a child exits early meanwhile.

        The condition may spin the caller's own node (e.g. until the aircraft crossed the field).
        """
        deadline = time.monotonic() + timeout
        while True:
            early = [e for e in self.poll() if e.failed]
            if early:
                tail = '; '.join(early[0].log_tail[-3:])
                raise NodeExitedError(f'{early[0].describe()} (log {early[0].log_path}: {tail})')
            if condition():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(interval)

    def stop(self, sig: int = signal.SIGINT) -> list[ChildExit]:
        """Send `sig` to every live child's group, SIGKILL after `stop_timeout`; reap them all.

        Returns the exits collected by this call (each child is reported once).
        """
        self.stopping = True
        for child in self.children:
            child.respawn_at = None
        collected = [self._reap(c, killed=False) for c in self.children
                     if c.exit is None and c.has_exited()]
        for child in self.alive:
            _signal_group(child.pid, sig)
        deadline = time.monotonic() + self.stop_timeout
        while True:
            for child in [c for c in self.children if c.exit is None and c.has_exited()]:
                collected.append(self._reap(child, killed=False))
            if not self.alive or time.monotonic() >= deadline:
                break
            time.sleep(_POLL_INTERVAL)
        for child in [c for c in self.children if c.exit is None]:
            _signal_group(child.pid, signal.SIGKILL)
            child.popen.wait()
            collected.append(self._reap(child, killed=True))
        return collected

    def kill(self) -> None:
        """SIGKILL every live child's group now (a running `stop()` then reaps them)."""
        for child in self.alive:
            _signal_group(child.pid, signal.SIGKILL)

    def _reap(self, child: Child, killed: bool) -> ChildExit:
        # The leader is a zombie until reaped, so its group id cannot be reused yet: clear any
        # process it left in its group, then reap.
        _signal_group(child.pid, signal.SIGKILL)
        returncode = child.popen.wait()
        early = not self.stopping
        respawning = (early and self.on_exit == 'respawn' and child.spec is not None
                      and child.spec.respawn and child.respawns < self.max_respawns)
        child.exit = ChildExit(child.name, child.pid, returncode, early=early,
                               killed=killed, log_path=child.log_path,
                               log_tail=_tail(child.log_path, self.log_tail_lines),
                               respawning=respawning)
        if respawning:
            child.respawn_at = time.monotonic() + child.spec.respawn_delay
        return child.exit


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def load_params(path: Path) -> dict:
    """A ROS 2 parameter YAML as a dict of node sections (LaunchError naming a bad file)."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise LaunchError(f'cannot read parameter file {path}: {error}') from None
    if not isinstance(data, dict):
        raise LaunchError(f'{path}: not a ROS 2 parameter file (no node sections)')
    return data


def node_parameters(params: Mapping, name: str) -> dict:
    """The `ros__parameters` of node `name` in a loaded parameter YAML ('/name' or 'name')."""
    for key in (name, f'/{name}'):
        section = params.get(key)
        if isinstance(section, Mapping):
            return dict(section.get('ros__parameters') or {})
    return {}


def _yaml_scalar(value: object) -> str:
    """`value` as the YAML text ROS parses back into the same type."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        if math.isnan(value):
            return '.nan'
        return repr(value) if math.isfinite(value) else ('.inf' if value > 0 else '-.inf')
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, list | tuple):
        return '[' + ', '.join(_yaml_scalar(v) for v in value) + ']'
    return str(value)


def ros_parameter(name: str, value: object) -> str:
    """`name:=value` for `--ros-args -p`, the value in the YAML ROS parses back to its type
    (a float stays a float: ROS rejects an int for a parameter declared as a double)."""
    return f'{name}:={_yaml_scalar(value)}'


def parameter_arguments(parameters: Mapping[str, object]) -> list[str]:
    """`-p name:=value` for each item of `parameters`, in order (appended after
    `--ros-args`; a later `-p` of the same name wins)."""
    argv: list[str] = []
    for name, value in parameters.items():
        argv += ['-p', ros_parameter(name, value)]
    return argv


def with_parameters(spec: ProcessSpec, parameters: Mapping[str, object]) -> ProcessSpec:
    """`spec` with `-p name:=value` of `parameters` appended to its argv."""
    return dataclasses.replace(spec, argv=spec.argv + tuple(parameter_arguments(parameters)))


def _typed_override(node_key: str, name: str, text: str, current: object) -> object:
    """The value of `--set node.name=text`, typed as the YAML types `name` (ROS keeps declared
    types)."""
    if isinstance(current, str):
        return text
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    where = f'--set {node_key}.{name}={text}'
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise LaunchError(f'{where}: expected true or false')
    elif isinstance(current, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise LaunchError(f'{where}: expected an integer')
    elif isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise LaunchError(f'{where}: expected a number')
        value = float(value)
    elif isinstance(current, list) and not isinstance(value, list):
        raise LaunchError(f'{where}: expected a YAML list like [a, b]')
    return value


def override_values(overrides: Sequence[str], params: Mapping,
                    keys: Sequence[str]) -> dict[str, dict[str, object]]:
    """`node.param=value` items -> {node key: {param: value}}, typed as the YAML's values
    (the one parser of `--set`, for `mi launch` and `mi run`).

    Only parameters that the parameter file names can be set (a typo is an error, not a
    silently ignored value); the node must be one of `keys`.
    """
    result: dict[str, dict[str, object]] = {k: {} for k in keys}
    for item in overrides:
        target, sep, text = item.partition('=')
        node_key, dot, name = target.partition('.')
        if not (sep and dot and node_key and name):
            raise LaunchError(f'--set {item}: expected node.param=value, e.g. fdm.rate_hz=50.0')
        node = graph_node(node_key)
        if node_key not in result:
            raise LaunchError(f'--set {item}: node {node_key!r} is not among the started nodes')
        known = node_parameters(params, node.name)
        if name not in known:
            raise LaunchError(f'--set {item}: the parameter file has no {name!r} for '
                              f'{node.name} (it has: {", ".join(sorted(known)) or "none"})')
        result[node_key][name] = _typed_override(node_key, name, text, known[name])
    return result


def load_overrides(overrides: Sequence[str], params_file: str = '',
                   keys: Sequence[str] | None = None) -> dict[str, dict[str, object]]:
    """`override_values` against a parameter file ('' = the installed graph.yaml)."""
    path = Path(params_file) if params_file else default_params_file()
    return override_values(overrides, load_params(path),
                           [n.key for n in GRAPH_NODES] if keys is None else keys)


def parse_overrides(overrides: Sequence[str], params: Mapping,
                    keys: Sequence[str]) -> dict[str, list[str]]:
    """`node.param=value` items -> `name:=value` arguments of `-p` per node key."""
    return {key: [ros_parameter(name, value) for name, value in values.items()]
            for key, values in override_values(overrides, params, keys).items()}


def graph_processes(launch: GraphLaunch) -> list[ProcessSpec]:
    """The argv of each selected node, in the table's start order."""
    if not launch.nodes:
        raise LaunchError('no nodes selected')
    for key in launch.nodes:
        graph_node(key)
    keys = [n.key for n in GRAPH_NODES if n.key in launch.nodes]
    params_file = Path(launch.params_file) if launch.params_file else default_params_file()
    params_file = params_file.resolve()
    overrides = parse_overrides(launch.overrides, load_params(params_file), keys)
    processes = []
    for key in keys:
        node = graph_node(key)
        argv = [str(find_executable(node)), '--ros-args', '--params-file', str(params_file),
                '-r', f'__node:={node.name}']
        for override in overrides[key]:
            argv += ['-p', override]
        processes.append(ProcessSpec(key, tuple(argv), respawn=node.respawn,
                                     respawn_delay=node.respawn_delay))
    return processes
