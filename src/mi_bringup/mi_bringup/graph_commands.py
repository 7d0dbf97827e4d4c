"""`mi launch` (the graph as OS processes) and `mi topic ...` (inspection without ros2cli).

rclpy is imported inside the `mi topic` handlers only; `mi launch` never imports it.
"""

from __future__ import annotations

import argparse
import signal
import tempfile
import threading
from pathlib import Path

from mi_bringup.graph_nodes import GRAPH_NODES

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_launch(subparsers)
    _register_topic(subparsers)


def _register_launch(subparsers: argparse._SubParsersAction) -> None:
    keys = ','.join(n.key for n in GRAPH_NODES)
    launch = subparsers.add_parser(
        'launch', help='start the graph\'s nodes as separate processes (no ros2 launch needed)',
        description='Start the nodes with the parameter YAML, one process and one log file '
                    'each, until Ctrl-C or SIGTERM; then stop every node (SIGKILL after '
                    '--stop-timeout). Exit status 1 if a node exited early.')
    launch.add_argument('--params', metavar='FILE', default='',
                        help='parameter YAML (default: mi_bringup config/graph.yaml)')
    launch.add_argument('--nodes', metavar='LIST', default=keys,
                        help=f'comma-separated nodes to start (default: {keys})')
    launch.add_argument('--set', dest='overrides', metavar='NODE.PARAM=VALUE', action='append',
                        default=[], help='override a parameter of the YAML for this run '
                                         '(repeatable), e.g. --set fdm.pacing=lockstep')
    launch.add_argument('--log-dir', metavar='DIR', default='',
                        help='directory of the nodes\' logs (default: a new temporary one)')
    launch.add_argument('--on-exit', choices=('stop', 'continue', 'respawn'), default='stop',
                        help='when a node exits early: stop the others (default), keep them, '
                             'or start it again after its respawn delay (at most '
                             '--max-respawns times, then stop; an FDM resumes its flight with '
                             '--set fdm.checkpoint=FILE --set fdm.resume=true)')
    launch.add_argument('--max-respawns', type=int, default=3, metavar='N',
                        help='respawns per node under --on-exit respawn (default 3)')
    launch.add_argument('--stop-timeout', type=float, default=5.0, metavar='S',
                        help='seconds from the stop signal to SIGKILL (default 5)')
    launch.set_defaults(handler=_launch)


def _say(text: str) -> None:
    print(f'mi launch: {text}', flush=True)


def _report(exit_, verbose_tail: bool) -> None:
    _say(exit_.describe())
    if verbose_tail and exit_.log_tail:
        _say(f'last lines of {exit_.log_path}:')
        for line in exit_.log_tail:
            print(f'  | {line}', flush=True)


def _launch(args: argparse.Namespace) -> int:
    from mi_bringup.launcher import GraphLaunch, Launcher, graph_processes

    nodes = tuple(k.strip() for k in args.nodes.split(',') if k.strip())
    processes = graph_processes(GraphLaunch(nodes=nodes, params_file=args.params,
                                            overrides=tuple(args.overrides)))
    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='mi-launch-'))
    launcher = Launcher(processes, log_dir, on_exit=args.on_exit,
                        stop_timeout=args.stop_timeout, max_respawns=args.max_respawns,
                        on_event=_say)
    received: list[int] = []
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        if stop.is_set():  # a second Ctrl-C: no more waiting
            launcher.kill()
        received.append(signum)
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in _STOP_SIGNALS}
    try:
        _say(f'logs in {log_dir}')
        launcher.start()
        for child in launcher.children:
            _say(f'started {child.name} (pid {child.pid}): {" ".join(child.argv)}')
        early = False
        while not stop.wait(0.1):
            for exit_ in launcher.poll():
                early = early or exit_.failed
                _report(exit_, verbose_tail=exit_.early or exit_.returncode != 0)
            if not launcher.alive and not launcher.respawn_pending:
                break
        if launcher.alive:
            sig = received[0] if received else signal.SIGINT
            _say(f'stopping {len(launcher.alive)} node(s) ({signal.Signals(sig).name})')
            for exit_ in launcher.stop(sig):
                _report(exit_, verbose_tail=exit_.killed)
    finally:
        launcher.stop()  # idempotent; stops what is left after an error too
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 1 if early else 0


def _register_topic(subparsers: argparse._SubParsersAction) -> None:
    topic = subparsers.add_parser('topic', help='list topics and echo messages as YAML '
                                                '(as ros2 topic, without ros2cli)')
    commands = topic.add_subparsers(dest='topic_command', metavar='SUBCOMMAND', required=True)

    listing = commands.add_parser('list', help='topics of the live graph')
    listing.add_argument('-t', '--show-types', action='store_true',
                         help='also print each topic\'s message type')
    listing.add_argument('--spin-time', type=float, default=1.5, metavar='S',
                         help='seconds of discovery before printing (default 1.5)')
    listing.add_argument('--run', metavar='DIR', default='',
                         help='attach to the ROS domain of a live `mi run` directory')
    listing.set_defaults(handler=_topic_list)

    echo = commands.add_parser('echo', help='print the messages of a topic as YAML')
    echo.add_argument('topic', metavar='TOPIC')
    echo.add_argument('--once', action='store_true', help='print one message and exit')
    echo.add_argument('--count', type=int, default=0, metavar='N',
                      help='exit after N messages (default: until Ctrl-C)')
    echo.add_argument('--qos-reliability', choices=('reliable', 'best_effort'), default=None,
                      help='default: reliable only if every publisher is')
    echo.add_argument('--qos-durability', choices=('transient_local', 'volatile'),
                      default=None, help='default: transient_local only if every publisher is')
    echo.add_argument('--qos-depth', type=int, default=10, metavar='N')
    echo.add_argument('--wait', type=float, default=10.0, metavar='S',
                      help='seconds to wait for a publisher of TOPIC (default 10)')
    echo.add_argument('--run', metavar='DIR', default='',
                      help='attach to the ROS domain of a live `mi run` directory')
    echo.set_defaults(handler=_topic_echo)

    pub = commands.add_parser('pub', help='publish a message given as YAML')
    pub.add_argument('topic', metavar='TOPIC')
    pub.add_argument('type_name', metavar='TYPE', help='e.g. mi_interfaces/msg/ControlSurfaces')
    pub.add_argument('values', metavar='VALUES', nargs='?', default='',
                     help="YAML mapping of fields, e.g. '{elevator: 0.05, throttle: 0.6}'")
    times = pub.add_mutually_exclusive_group()
    times.add_argument('-1', '--once', action='store_true',
                       help='publish one message (after a subscription matched) and exit')
    times.add_argument('-t', '--times', type=int, default=0, metavar='N',
                       help='publish N messages and exit (default: until Ctrl-C)')
    pub.add_argument('-r', '--rate', type=float, default=1.0, metavar='HZ',
                     help='publishing rate (default 1 Hz)')
    pub.add_argument('-w', '--wait-matching-subscriptions', dest='wait_matching', type=int,
                     default=None, metavar='N',
                     help='wait for N subscriptions first (default 1 with --once/--times)')
    pub.add_argument('--wait', type=float, default=10.0, metavar='S',
                     help='seconds to wait for those subscriptions (default 10)')
    pub.add_argument('--qos-reliability', choices=('reliable', 'best_effort'),
                     default='reliable')
    pub.add_argument('--qos-durability', choices=('transient_local', 'volatile'),
                     default='volatile')
    pub.add_argument('--qos-depth', type=int, default=10, metavar='N')
    pub.add_argument('--run', metavar='DIR', default='',
                     help='attach to the ROS domain of a live `mi run` directory')
    pub.set_defaults(handler=_topic_pub)


def _attach(args: argparse.Namespace) -> None:
    """With --run DIR: this process' ROS_DOMAIN_ID becomes the run's (before rclpy starts)."""
    if args.run:
        from mi_bringup.domains import attach

        attach(Path(args.run))


def _topic_list(args: argparse.Namespace) -> int:
    _attach(args)
    from mi_bringup.topic_node import list_topics

    for name, types in list_topics(args.spin_time):
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


def _topic_echo(args: argparse.Namespace) -> int:
    _attach(args)
    from mi_bringup.topic_node import EchoSettings, echo

    count = 1 if args.once else args.count
    settings = EchoSettings(topic=args.topic, count=count, reliability=args.qos_reliability,
                            durability=args.qos_durability, depth=args.qos_depth,
                            wait=args.wait)
    echo(settings, lambda text: print(text, end='---\n', flush=True))
    return 0


def _topic_pub(args: argparse.Namespace) -> int:
    _attach(args)
    from mi_bringup.topic_node import PubSettings, publish

    times = 1 if args.once else args.times
    wait_matching = (1 if times else 0) if args.wait_matching is None else args.wait_matching
    settings = PubSettings(topic=args.topic, type_name=args.type_name, values=args.values,
                           times=times, rate=args.rate, wait_matching=wait_matching,
                           wait=args.wait, reliability=args.qos_reliability,
                           durability=args.qos_durability, depth=args.qos_depth)
    publish(settings, lambda count: print(f'publishing #{count}', flush=True))
    return 0
