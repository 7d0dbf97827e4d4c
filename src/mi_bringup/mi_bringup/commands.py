"""`mi bag ...`: record a live graph into a bag, replay a bag, summarise a bag.

rclpy is imported inside the handlers, so `mi --help` and `mi bag info` stay light.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    bag = subparsers.add_parser('bag', help='record, replay and inspect rosbag2 (MCAP) bags')
    commands = bag.add_subparsers(dest='bag_command', metavar='SUBCOMMAND', required=True)

    record = commands.add_parser(
        'record', help='record topics of the live graph into a new bag directory')
    record.add_argument('output', metavar='OUTPUT_DIR', help='bag directory to create')
    chosen = record.add_mutually_exclusive_group(required=True)
    chosen.add_argument('--topics', nargs='+', metavar='T', help='topics to record')
    chosen.add_argument('--all', action='store_true',
                        help='every topic, including ones appearing later '
                             '(except /rosout, /parameter_events)')
    record.add_argument('--overwrite', action='store_true',
                        help='replace OUTPUT_DIR if it is an existing bag')
    record.add_argument('--duration', type=float, default=0.0, metavar='S',
                        help='stop after S seconds (default: until Ctrl-C / SIGTERM)')
    record.add_argument('--max-messages', type=int, default=0, metavar='N',
                        help='stop after N messages over all topics')
    record.set_defaults(handler=_record)

    play = commands.add_parser('play', help='replay a bag with its recorded timing')
    play.add_argument('bag', metavar='BAG_DIR')
    play.add_argument('--rate', type=float, default=1.0, metavar='R',
                      help='speed factor (2 = twice as fast)')
    play.add_argument('--loop', action='store_true', help='start over at the end, until Ctrl-C')
    play.add_argument('--clock', action='store_true', help='publish the bag time on /clock')
    play.add_argument('--topics', nargs='+', metavar='T', default=(),
                      help='replay only these topics')
    play.add_argument('--wait', type=float, default=3.0, metavar='S',
                      help='wait up to S seconds for every topic to have a subscriber')
    play.set_defaults(handler=_play)

    info = commands.add_parser('info', help='topics, types, counts and duration of a bag')
    info.add_argument('bag', metavar='BAG_DIR')
    info.set_defaults(handler=_info)


def _record(args: argparse.Namespace) -> int:
    from mi_bringup.recorder_node import RecorderSettings, record

    settings = RecorderSettings(output=args.output, topics=tuple(args.topics or ()),
                                overwrite=args.overwrite, duration=args.duration,
                                max_messages=args.max_messages)
    counts = record(settings)
    print(f'recorded {sum(counts.values())} messages into {args.output}')
    for topic, count in sorted(counts.items()):
        print(f'  {topic}: {count}')
    for topic in sorted(set(settings.topics) - set(counts)):
        print(f'  {topic}: never published while recording')
    return 0


def _play(args: argparse.Namespace) -> int:
    from mi_bringup.player_node import PlayerSettings, play

    settings = PlayerSettings(bag=args.bag, rate=args.rate, loop=args.loop, clock=args.clock,
                              topics=tuple(args.topics), wait_for_subscribers=args.wait)
    counts = play(settings)
    print(f'played {sum(counts.values())} messages from {args.bag}')
    return 0


def _info(args: argparse.Namespace) -> int:
    from mi_bringup.bag_io import read_info

    info = read_info(args.bag)
    print(f'bag:       {info.path}')
    print(f'storage:   {info.storage} (rosbag2 metadata version {info.version})')
    print(f'messages:  {info.message_count}')
    print(f'duration:  {info.duration_ns / 1e9:.3f} s')
    print(f'start:     {info.start_ns / 1e9:.9f} s since the epoch')
    width = max((len(t.name) for t in info.topics), default=0)
    for topic in info.topics:
        print(f'  {topic.name:<{width}}  {topic.msgtype}  {topic.count}')
    return 0
