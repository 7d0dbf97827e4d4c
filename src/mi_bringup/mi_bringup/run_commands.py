"""`mi run`: the main job. The four nodes fly an obstacle field as four OS processes, every topic
is recorded into a new MCAP bag under bags/, and the outcome is printed with a PNG of the flight.

Layout of one run (never overwritten: the directory name holds the date, time and field)::

    bags/<YYYYmmdd-HHMMSS>_seed3/
        bag/            rosbag2 directory (metadata.yaml + MCAP), every topic
        flight.png      field, plans (orange), flown path (blue), interruption points
        summary.json    run settings and outcome; summary.md the same as a page
        logs/           one log file per process
        ros_domain_id   the run's ROS domain, from the start (`mi topic echo --run DIR`)
        fdm.checkpoint  the FDM's, every state: a respawned FDM resumes the flight from it

Each run takes a free ROS_DOMAIN_ID under a lock (unless ROS_DOMAIN_ID is set) with discovery on
this host (mi_bringup.domains), so runs at once never hear each other. A node that dies is
respawned, at most `--respawns` times (default 3; counted in summary.json).

Lockstep pacing (default): the FDM steps once the controller answered the state and, on the
decision states (every `decision_period` of the profile, the harness's dt), the sensor and the
planner acknowledged it: the sensor senses, the planner decides on that map, the controller
flies the plan decided on the state from that state on, as the in-process harness does. It
holds state 0 until every subscriber (the recorder and this command's monitor included) is
matched, so the bag starts at step 0 and has every step. The
planner's time budgets then run on a counting clock, so a seed flies the same way every time.
Real-time pacing runs on wall time (wall budgets; the first states may precede the recorder).
The planner flies a flight profile (mi_planner.profile, `--profile`, default `reported`: the
settings of the Sec. IV.D tables); summary.json records the profile and every planner parameter.

`mi replay-planner BAG` replays a bag's states and obstacle maps into a fresh planner and checks
that its plans and InterruptionEvents are the recorded ones (mi_bringup.replay_node).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from mi_bringup.domains import run_domain, write_domain_file
from mi_common.errors import MiError

DEFAULT_SEED = 3          # a field that needs an interruption (tests/test_graph_flight.py)
DEFAULT_MAX_TIME = 90.0   # [s] sim time
RATE_HZ = 100.0           # [Hz] FDM rate (graph.yaml default)
TURBULENCE = ('none', 'light', 'moderate', 'severe')  # mi_fdm.air's intensities
LOCKSTEP_TIMEOUT = 5.0    # [s] wall: a slow planner decision is waited for, never skipped
LOCKSTEP_ACKS = ('mi_sensor_node', 'mi_planner')
STATE_SUBSCRIBERS = 3     # of /aircraft/state: controller, recorder, the run monitor
DECISION_SUBSCRIBERS = 3  # of /aircraft/decision_state: sensor, planner, recorder
# subscriptions of the other nodes' streams before the FDM starts (its own wait for the rest):
# the recorder on each, the monitor too on /tracking_error and, with the planner and the
# controller, on /lockstep/ack; a stream the recorder matched late would miss its first messages
STREAM_SUBSCRIBERS = {'/controls': 1, '/tracking_error': 2, '/interruptions': 1}
ACK_SUBSCRIBERS = 4       # of /lockstep/ack (lockstep): planner, controller, monitor, recorder
QUIET_TIME = 0.5          # [s] wall without messages after the FDM stopped: nothing in flight
STOP_TIMEOUT = 10.0       # [s] from SIGINT to SIGKILL
START_TIMEOUT = 60.0      # [s] wall for the nodes to load their libraries and subscribe


class RunError(MiError):
    """A run that cannot start or did not finish (bad options, a node exited early, hung)."""


@dataclass(frozen=True)
class RunOptions:
    """What `mi run` flies. field_file '' = the generated field of field_seed; max_time [s]
    sim time; bags_dir: parent of the run directory; name: appended to its name; profile: the
    flight profile of the planner (mi_planner.profile); controller: the primitive tracker's
    tuning (mi_controller.controller.CONTROLLER_TUNINGS); overrides: `node.param=value` items
    of `--set` (as `mi launch`'s, set after everything `mi run` sets)."""

    field_seed: int = DEFAULT_SEED
    field_file: str = ''
    interruption: bool = True
    pacing: str = 'lockstep'
    bags_dir: str = 'bags'
    max_time: float = DEFAULT_MAX_TIME
    name: str = ''
    profile: str = 'reported'
    controller: str = 'default'
    overrides: tuple[str, ...] = ()
    discovery: str = 'localhost'
    respawns: int = 3  # per node: a node that dies is started again (0 = the run fails)
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s] steady wind, ENU
    wind_known: bool = True  # the planner plans in `wind` (False: in still air)
    turbulence: str = 'none'  # Dryden intensity (mi_fdm.air)
    air_seed: int = 0
    mismatch_seed: int = -1  # >= 0: the FDM flies the Drift perturbed by this seed

    def __post_init__(self) -> None:
        if self.pacing not in ('lockstep', 'realtime'):
            raise RunError(f'pacing must be lockstep or realtime, got {self.pacing!r}')
        if not (math.isfinite(self.max_time) and self.max_time > 0):
            raise RunError(f'--max-time must be > 0 s, got {self.max_time}')
        if self.name and not all(c.isalnum() or c in '-_.' for c in self.name):
            raise RunError(f'--name {self.name!r}: use letters, digits, - _ . only')
        if self.discovery not in ('localhost', 'subnet'):
            raise RunError(f'discovery must be localhost or subnet, got {self.discovery!r}')
        if self.respawns < 0:
            raise RunError(f'--respawns must be >= 0, got {self.respawns}')
        if self.field_seed < 0:
            raise RunError(f'--field-seed must be >= 0, got {self.field_seed}')
        if len(self.wind) != 3 or not all(math.isfinite(w) for w in self.wind):
            raise RunError(f'--wind takes E,N,U in m/s, got {",".join(map(str, self.wind))}')
        if self.turbulence not in TURBULENCE:
            raise RunError(f'--turbulence must be one of {", ".join(TURBULENCE)}, got '
                           f'{self.turbulence!r}')
        if self.air_seed < 0:
            raise RunError(f'--air-seed must be >= 0, got {self.air_seed}')
        self.flight_profile()  # an unknown name is a usage error before anything starts
        self.controller_parameters()
        self.override_values()  # so is an unknown node, parameter or a mistyped value

    def flight_profile(self):
        from mi_planner.profile import profile_named

        return profile_named(self.profile)

    def controller_parameters(self) -> dict:
        """The controller node's parameters of the `controller` tuning: the fields where it
        differs from graph.yaml's defaults (mi_controller.controller.DEFAULT_SETTINGS)."""
        from mi_controller.controller import CONTROLLER_TUNINGS, DEFAULT_SETTINGS

        if self.controller not in CONTROLLER_TUNINGS:
            raise RunError(f'--controller must be one of {", ".join(CONTROLLER_TUNINGS)}, got '
                           f'{self.controller!r}')
        tuning = CONTROLLER_TUNINGS[self.controller]
        return {f.name: getattr(tuning, f.name) for f in dataclasses.fields(tuning)
                if getattr(tuning, f.name) != getattr(DEFAULT_SETTINGS, f.name)}

    def override_values(self) -> dict[str, dict]:
        """{node key: {param: value}} of `overrides`, typed as graph.yaml's values."""
        from mi_bringup.launcher import load_overrides

        return load_overrides(self.overrides)

    @property
    def max_steps(self) -> int:
        return round(self.max_time * RATE_HZ)

    def describe(self) -> dict:
        """JSON-ready settings of the run."""
        return {'field': self.field_file or f'seed {self.field_seed}',
                'interruption': self.interruption, 'pacing': self.pacing,
                'max_time': self.max_time, 'rate_hz': RATE_HZ,
                'profile': self.profile, 'controller': self.controller, 'name': self.name,
                'overrides': list(self.overrides),
                'discovery': self.discovery, 'max_respawns': self.respawns,
                'wind_enu': list(self.wind), 'wind_known': self.wind_known,
                'turbulence': self.turbulence,
                'air_seed': self.air_seed, 'mismatch_seed': self.mismatch_seed,
                'fdm_params_hash': self.params_hashes()}

    def params_hashes(self) -> dict:
        """The Drift parameter hashes: `nominal` (the library, planner and controller) and
        `flown` (the FDM: the same unless --mismatch-seed)."""
        import numpy as np

        from mi_fdm.params import DRIFT, params_hash, perturbed_params

        flown = (DRIFT if self.mismatch_seed < 0 else
                 perturbed_params(DRIFT, np.random.default_rng(self.mismatch_seed)))
        return {'nominal': params_hash(DRIFT), 'flown': params_hash(flown)}


def register(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser(
        'run', help='fly an obstacle field with the four nodes, record a bag, print the outcome',
        description='Start the FDM, sensor, planner and controller as separate processes and a '
                    'bag recorder on every topic; fly until the goal line, a collision with the '
                    'field, the ground or --max-time; print the outcome and write a PNG and a '
                    'summary beside the bag. Exit status 0 when the flight was flown to its end '
                    '(crossed or not), 130 when Ctrl-C cut it (the report covers what was '
                    'flown), 1 when a node failed, 2 on a usage error.')
    where = run.add_mutually_exclusive_group()
    where.add_argument('--field-seed', type=int, default=DEFAULT_SEED, metavar='N',
                       help=f'generated field of seed N (default {DEFAULT_SEED})')
    where.add_argument('--field', metavar='FILE', default='',
                       help='obstacle field YAML (mi field generate writes them)')
    run.add_argument('--no-interruption', action='store_true',
                     help='fly the baseline Maneuver Automaton (no switching mid-maneuver)')
    run.add_argument('--pacing', choices=('lockstep', 'realtime'), default='lockstep',
                     help='lockstep: as fast as possible, deterministic (default); '
                          'realtime: wall-clock 100 Hz')
    run.add_argument('--bags-dir', default='bags', metavar='DIR',
                     help='where the run directory is created (default bags)')
    run.add_argument('--max-time', type=float, default=DEFAULT_MAX_TIME, metavar='S',
                     help=f'sim-time limit [s] (default {DEFAULT_MAX_TIME:g})')
    run.add_argument('--name', default='', help='appended to the run directory name')
    run.add_argument('--profile', default='reported', metavar='NAME',
                     help='flight profile of the planner (mi_planner.profile: reported, '
                          'agile (for the agile library), montecarlo; default reported)')
    run.add_argument('--controller', default='default', choices=('default', 'moving-air'),
                     help='primitive tracker tuning (mi_controller.controller.'
                          'CONTROLLER_TUNINGS): default (graph.yaml\'s), or moving-air (firmer '
                          'along-track and L1 loops and the energy-to-pitch term, for '
                          'turbulence and a wrong model: docs/results/robustness)')
    run.add_argument('--set', dest='overrides', metavar='NODE.PARAM=VALUE', action='append',
                     default=[], help='set a node parameter for this run (repeatable, as `mi '
                                      'launch --set`; after what mi run sets), e.g. --set '
                                      'fdm.clock_period=1')
    run.add_argument('--discovery', choices=('localhost', 'subnet'), default='localhost',
                     help='DDS discovery range: this host only (default) or the subnet (nodes '
                          'on several hosts); the run takes a free ROS_DOMAIN_ID unless '
                          'ROS_DOMAIN_ID is set')
    run.add_argument('--respawns', type=int, default=3, metavar='N',
                     help='a node that dies is started again, at most N times per node '
                          '(default 3; the FDM resumes from its checkpoint in the run '
                          'directory); 0: a node that dies fails the run')
    run.add_argument('--wind', type=_wind, default=(0.0, 0.0, 0.0), metavar='E,N,U',
                     help='steady wind [m/s], where the air moves to, east, north, up '
                          '(default still air); the FDM flies in it and the planner plans '
                          'in it (its plans, and so the controller\'s reference, drift with '
                          'it) unless --wind-unknown')
    run.add_argument('--wind-unknown', action='store_true',
                     help='the planner and controller do not know --wind: they plan and '
                          'track the still-air library (the unknown-wind experiment)')
    run.add_argument('--turbulence', default='none', choices=TURBULENCE,
                     help='Dryden turbulence, MIL-F-8785C low altitude (default none)')
    run.add_argument('--air-seed', type=int, default=0, metavar='S',
                     help='seed of the turbulence stream (default 0)')
    run.add_argument('--mismatch-seed', type=int, default=-1, metavar='S',
                     help='the FDM flies the Drift perturbed by seed S (aero +-15 %%, mass '
                          'and inertia +-10 %%, thrust +-10 %%) while the library, planner and '
                          'controller keep the nominal model (default: nominal)')
    run.add_argument('--compare-harness', action='store_true',
                     help='lockstep only: then fly the in-process harness from the same start '
                          '(same profile, counting clock, FDM in the loop) and compare plans, '
                          'interruption events and states exactly; exit 1 at a difference, '
                          'printed in one line')
    run.set_defaults(handler=_run)


    replay = subparsers.add_parser(
        'replay-planner', help='replay a bag\'s states and obstacles into a fresh planner and '
                               'compare its plans and interruptions with the recorded ones',
        description='Lockstep, as fast as possible: state k is sent once the planner '
                    'acknowledged state k-1. Exit status 0 when every plan (ids, primitives, '
                    'stamps) and InterruptionEvent (primitives, switch samples) is reproduced.')
    replay.add_argument('bag', metavar='BAG_DIR')
    replay.add_argument('--discovery', choices=('localhost', 'subnet'), default='localhost',
                        help='DDS discovery range (default localhost); a free ROS_DOMAIN_ID is '
                             'taken unless ROS_DOMAIN_ID is set')
    replay.set_defaults(handler=_replay)


def _wind(text: str) -> tuple[float, float, float]:
    """`E,N,U` [m/s] of --wind."""
    try:
        values = tuple(float(v) for v in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: three numbers E,N,U in m/s') from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f'{text!r}: three numbers E,N,U in m/s')
    return values


def _say(text: str) -> None:
    print(f'mi run: {text}', flush=True)


def _load_field(options: RunOptions):
    from mi_sensor.field import field_from_seed, load_field

    return load_field(options.field_file) if options.field_file else field_from_seed(
        options.field_seed, options.flight_profile().field)


def new_run_dir(options: RunOptions, now: datetime.datetime | None = None) -> Path:
    """Create and return a new directory `<bags_dir>/<date-time>_<field>[_nomi][_name][-k]`."""
    now = now or datetime.datetime.now()
    field = f'seed{options.field_seed}' if not options.field_file else Path(
        options.field_file).stem
    parts = [now.strftime('%Y%m%d-%H%M%S'), field]
    if not options.interruption:
        parts.append('nomi')
    if options.pacing == 'realtime':
        parts.append('realtime')
    if options.name:
        parts.append(options.name)
    base = Path(options.bags_dir) / '_'.join(parts)
    Path(options.bags_dir).mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        path = base if k == 1 else base.with_name(f'{base.name}-{k}')
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise RunError(f'no free run directory name beside {base}')


CHECKPOINT = 'fdm.checkpoint'  # in the run directory: the FDM's, for a respawn to resume


def node_parameters(options: RunOptions, field,
                    checkpoint: Path | None = None) -> dict[str, dict]:
    """The run's parameters per node key, set after graph.yaml's (the `--set` overrides
    last)."""
    lockstep = options.pacing == 'lockstep'
    profile = options.flight_profile()
    sensor = {'lockstep_ack': lockstep, 'step_period': profile.decision_period}
    sensor.update({'field_file': str(Path(options.field_file).resolve())} if options.field_file
                  else {'field_seed': options.field_seed, **dataclasses.asdict(profile.field)})
    planner = dict(profile.planner_parameters(), lockstep_ack=lockstep,
                   sensor_node=LOCKSTEP_ACKS[0] if lockstep else '',
                   interruption=options.interruption, field_length=float(field.length),
                   field_width=float(field.width),
                   wind=[float(w) for w in options.wind] if options.wind_known
                   else [0.0, 0.0, 0.0],
                   clock_tick=profile.clock_tick if lockstep else 0.0)
    parameters = {
        'fdm': {'pacing': options.pacing, 'initial_altitude': float(field.start_altitude),
                'max_steps': options.max_steps, 'lockstep_timeout': LOCKSTEP_TIMEOUT,
                'lockstep_acks': list(LOCKSTEP_ACKS) if lockstep else [],
                'decision_period': profile.decision_period,
                'wait_for_subscribers': (STATE_SUBSCRIBERS + DECISION_SUBSCRIBERS) if lockstep
                else 0,
                'wait_for_recorders': 1 if lockstep else 0,
                'wind': [float(w) for w in options.wind], 'turbulence': options.turbulence,
                'air_seed': options.air_seed, 'mismatch_seed': options.mismatch_seed},
        'sensor': sensor,
        'planner': planner,
        'controller': {'step_period': profile.decision_period,
                       'planner_node': LOCKSTEP_ACKS[1] if lockstep else '',
                       **options.controller_parameters()},
    }
    if checkpoint is not None:  # the same argv starts the flight and resumes it
        parameters['fdm'].update(checkpoint=str(Path(checkpoint).resolve()), resume=True)
    for key, values in options.override_values().items():
        parameters[key].update(values)
    return parameters


def check_start(options: RunOptions, field) -> None:
    """RunError naming the obstacles whose bumper (the planner's `bumper` of the run's
    profile, or its `--set`) holds the start (graph.yaml's initial_north / initial_east, or
    their `--set`): the planner could never make a first plan there."""
    import numpy as np

    parameters = node_parameters(options, field)
    bumper = float(parameters['planner']['bumper'])
    fdm = parameters['fdm']
    start = np.array([[float(fdm.get('initial_north', 0.0)),
                       float(fdm.get('initial_east', 0.0))]])
    obstacles = field.obstacle_set()
    if not len(obstacles):
        return
    clearance = obstacles.clearance(start)[0]
    inside = [(int(i), float(c)) for i, c in zip(obstacles.ids, clearance, strict=True)
              if c <= bumper]
    if inside:
        named = ', '.join(f'{type(obstacles.get(i)).__name__.lower()} {i} ({c:.1f} m away)'
                          for i, c in sorted(inside, key=lambda item: item[1]))
        raise RunError(f'the start ({start[0, 0]:g}, {start[0, 1]:g}) m is within the '
                       f'{bumper:g} m bumper of {named}: the planner cannot plan from there')


def graph_specs(options: RunOptions, field, bag: Path,
                checkpoint: Path | None = None) -> tuple[list, list]:
    """(processes of the sensor, planner, controller and recorder; the FDM's, with its
    `checkpoint` file if given). The graph's nodes may be respawned (graph_nodes.GRAPH_NODES),
    the recorder not (a new one would start a new bag)."""
    from mi_bringup.graph_nodes import GraphNode, find_executable
    from mi_bringup.launcher import GraphLaunch, ProcessSpec, graph_processes, with_parameters

    extra = node_parameters(options, field, checkpoint)
    specs = [with_parameters(spec, extra[spec.name]) for spec in graph_processes(GraphLaunch())]
    recorder = find_executable(GraphNode('recorder', 'mi_bag_recorder', 'mi_bringup',
                                         'mi_bag_recorder'))
    specs.append(with_parameters(ProcessSpec('recorder', (str(recorder), '--ros-args')),
                                 {'output': str(bag)}))
    fdm = [s for s in specs if s.name == 'fdm']
    return [s for s in specs if s.name != 'fdm'], fdm


def _failure(graph, deadline: float, what: str, logs: Path, executor, *more) -> str | None:
    """Spin once; a message when a process exited early or the deadline passed."""
    executor.spin_once(timeout_sec=0.05)
    for launcher in (graph, *more):
        early = [e for e in launcher.poll() if e.failed]
        if early:
            tail = '; '.join(early[0].log_tail[-3:])
            return f'{early[0].describe()} (log {early[0].log_path}: {tail})'
    if time.monotonic() > deadline:
        return f'timed out waiting for {what}; logs in {logs}'
    return None


def _listening(monitor, lockstep: bool) -> bool:
    """The controller and the monitor take the states, the sensor and the planner the decision
    states (the recorder subscribes to the FDM's topics once the FDM publishes; the FDM's
    wait_for_subscribers and wait_for_recorders count it), the recorder takes the other nodes'
    streams (STREAM_SUBSCRIBERS); in lockstep also the planner and the controller each other's
    predecessor's LockstepAck (sensor -> planner -> controller: a decision state waits for
    them), and the recorder the acks, so no ack of state 0 is lost."""
    return (monitor.count_subscribers('/aircraft/state') >= STATE_SUBSCRIBERS - 1
            and monitor.count_subscribers('/aircraft/decision_state') >= DECISION_SUBSCRIBERS - 1
            and all(monitor.count_subscribers(topic) >= count
                    for topic, count in STREAM_SUBSCRIBERS.items())
            and (not lockstep or (monitor.count_subscribers('/lockstep/ack') >= ACK_SUBSCRIBERS
                                  and monitor.count_publishers('/lockstep/ack') >= 2)))


def fly_graph(options: RunOptions, field, run_dir: Path, wall_timeout: float,
              respawns: dict | None = None) -> str:
    """Run the graph until the flight is over; return the monitor's end reason. Every process
    is stopped on return (the FDM first, the rest once nothing is in flight). `respawns`
    receives how often each node was started again."""
    from rclpy.executors import SingleThreadedExecutor

    from mi_bringup.launcher import Launcher
    from mi_bringup.run_monitor_node import RunMonitor
    from mi_common.ros_runtime import ros_session

    respawns = {} if respawns is None else respawns
    others, fdm_spec = graph_specs(options, field, run_dir / 'bag',
                                   run_dir / CHECKPOINT if options.respawns else None)
    logs = run_dir / 'logs'
    with ros_session([]) as (context, stop):
        monitor = RunMonitor(field, options.max_time, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(monitor)
        policy = dict(on_exit='respawn' if options.respawns else 'stop',
                      max_respawns=options.respawns, on_event=_say, stop_timeout=STOP_TIMEOUT)
        graph = Launcher(others, logs, **policy)
        fdm = Launcher(fdm_spec, logs, **policy)
        failure = None
        try:
            graph.start()
            # The FDM starts once the sensor, planner and controller listen (and this monitor,
            # and in lockstep the chain of acks): they all get the same first state, whichever
            # process started faster.
            deadline = time.monotonic() + START_TIMEOUT
            while not _listening(monitor, options.pacing == 'lockstep') and not stop.is_set():
                failure = _failure(graph, deadline, 'the nodes to subscribe', logs, executor)
                if failure:
                    break
            else:
                fdm.start()
            deadline = time.monotonic() + wall_timeout
            while failure is None and monitor.end is None and not stop.is_set():
                failure = _failure(graph, deadline, f'the end of the flight (at step '
                                                    f'{monitor.last_step})', logs, executor,
                                   fdm)
        finally:
            fdm.stop()
            quiet_deadline = time.monotonic() + STOP_TIMEOUT
            while monitor.quiet_for() < QUIET_TIME and time.monotonic() < quiet_deadline:
                executor.spin_once(timeout_sec=0.05)
            graph.stop()
            executor.shutdown()
            monitor.destroy_node()
        respawns.update(graph.respawn_counts())
        respawns.update(fdm.respawn_counts())
        respawns.pop('recorder', None)
        if failure is not None:
            raise RunError(failure)
        return monitor.end or 'interrupted'


def plot_flight(path: Path, field, record, outcome, title: str) -> None:
    """PNG of the flight: field (true obstacles), plans orange, flown path blue, interruption
    points; east to the right, north up."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png
    from mi_sensor.plotting import draw_flight

    figure, axes = plt.subplots(figsize=(6, 2 + 8 * field.length / 750.0))
    plans = [plan.path for plan in record.plans if plan.time <= outcome.end_time + 1e-9]
    draw_flight(axes, field, plans, record.path[record.steps <= outcome.end_step],
                outcome.interruption_points)
    _, y_min, x_max, y_max = field.corridor
    axes.plot([y_min, y_max], [x_max, x_max], color='tab:green', lw=2, label='goal line')
    axes.set_title(title, fontsize='small')
    axes.legend(loc='lower right', fontsize='small')
    write_png(figure, path, overwrite=True)


def _run(args: argparse.Namespace) -> int:
    from mi_bringup.bag_io import BagError
    from mi_bringup.flight_report import assess, describe, load_flight, write_summary

    options = RunOptions(field_seed=args.field_seed, field_file=args.field,
                         interruption=not args.no_interruption, pacing=args.pacing,
                         bags_dir=args.bags_dir, max_time=args.max_time, name=args.name,
                         profile=args.profile, controller=args.controller,
                         overrides=tuple(args.overrides),
                         discovery=args.discovery, respawns=args.respawns, wind=args.wind,
                         wind_known=not args.wind_unknown,
                         turbulence=args.turbulence, air_seed=args.air_seed,
                         mismatch_seed=args.mismatch_seed)
    if args.compare_harness and options.pacing != 'lockstep':
        raise RunError('--compare-harness needs lockstep pacing (real time is not '
                       'deterministic)')
    field = _load_field(options)
    check_start(options, field)
    with run_domain(options.discovery) as domain:
        run_dir = new_run_dir(options)
        # `mi topic ... --run DIR` attaches
        write_domain_file(run_dir, domain.domain_id, domain.discovery)
        what = options.field_file or f'seed {options.field_seed}'
        _say(f'field {what} ({len(field.obstacles)} obstacles, {field.length:g} m), '
             f'interruption {"on" if options.interruption else "off"}, {options.pacing} '
             f'pacing, max {options.max_time:g} s; run directory {run_dir}')
        _say(domain.describe())
        started = time.monotonic()
        respawns: dict[str, int] = {}
        try:
            end = fly_graph(options, field, run_dir,
                            wall_timeout=120.0 + 20.0 * options.max_time, respawns=respawns)
        except RunError as error:
            _say(f'failed: {error}')
            return 1
        wall = time.monotonic() - started
    try:
        record = load_flight(run_dir / 'bag')
    except BagError as error:
        _say(f'{end} before the flight started: {error}; logs in {run_dir / "logs"}')
        return 1
    outcome = assess(record, field, options.max_time)
    run = dict(options.describe(), name=run_dir.name, wall_time=round(wall, 2),
               monitor_end=end, ros_domain_id=domain.domain_id,
               ros_domain_leased=domain.leased, respawns=respawns,
               bag_counts=record.counts,
               planner_parameters=node_parameters(options, field)['planner'])
    write_summary(outcome, run, run_dir / 'summary.json', run_dir / 'summary.md')
    title = (f'{what}, interruption {"on" if options.interruption else "off"}: '
             f'{"crossed" if outcome.crossed else outcome.reason} after '
             f'{outcome.distance:.0f} m, {outcome.interruptions} interruptions')
    plot_flight(run_dir / 'flight.png', field, record, outcome, title)
    _say(describe(outcome))
    _say(f'crossed: {"yes" if outcome.crossed else "no"}; distance flown {outcome.distance:.1f} '
         f'm; interruptions {outcome.interruptions}; mean tracking error '
         f'{outcome.mean_tracking_error:.2f} m')
    _say(f'{len(record.by_step())} states (steps 0..{int(record.steps.max())}), '
         f'{sum(record.counts.values())} messages on {len(record.counts)} topics; '
         f'{wall:.1f} s wall')
    _say(f'bag:     {run_dir / "bag"}')
    _say(f'png:     {run_dir / "flight.png"}')
    _say(f'summary: {run_dir / "summary.md"} ({run_dir / "summary.json"})')
    if end == 'interrupted':
        return 130
    return _compare_harness(options, field, record) if args.compare_harness else 0


def _compare_harness(options: RunOptions, field, record) -> int:
    """Fly the in-process twin of the run and print how it compares (mi_bringup.harness_compare):
    0 when identical, 1 at a difference."""
    from mi_bringup.harness_compare import effective_parameters, first_difference, fly_harness

    started = time.monotonic()
    twin = fly_harness(field, effective_parameters(node_parameters(options, field)),
                       options.max_time)
    difference, compared = first_difference(record, twin)
    wall = time.monotonic() - started
    if difference is not None:
        _say(f'harness: DIFFERENT, first at {difference}')
        return 1
    outcome = twin.outcome
    _say(f'harness: identical ({compared}); harness {outcome.reason} after '
         f'{outcome.path_length:.1f} m, {outcome.interruptions} interruptions; {wall:.1f} s wall')
    return 0


def _replay(args: argparse.Namespace) -> int:
    from mi_bringup.replay_node import replay_planner

    bag = Path(args.bag)
    summary = bag.parent / 'summary.json'
    if not summary.is_file():
        raise RunError(f'{summary} not found: replay-planner takes the bag of a `mi run` '
                       f'directory (its planner parameters are in summary.json)')
    parameters = json.loads(summary.read_text())['run']['planner_parameters']
    log_dir = Path(tempfile.mkdtemp(prefix='mi-replay-'))
    print(f'mi replay-planner: planner log in {log_dir}', flush=True)
    with run_domain(args.discovery) as domain:
        print(f'mi replay-planner: {domain.describe()}', flush=True)
        report = replay_planner(bag, parameters, log_dir)
    for line in report.lines():
        print(f'mi replay-planner: {line}', flush=True)
    return 0 if report.identical else 1
