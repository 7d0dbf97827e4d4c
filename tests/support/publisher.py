"""Test publisher process: `python -m support.publisher --stream TOPIC TYPE ... --out FILE`.

Latched topics (`--latched`, reliable + transient-local, depth 1) get one message at start.
Stream topics (reliable, volatile) get `--count` messages each at `--rate` [Hz] (absolute
schedule) after every stream topic has a subscriber (bounded by `--wait` [s]); message k of a
topic is `filled(type, seed=k)`. The serialized bytes of everything published go to `--out` as
JSON lines {"topic", "type", "index", "hex", "time_ns"}. Then the process waits for
acknowledgements and stays until SIGINT/SIGTERM (or `--linger` [s]) so latched data stays
available.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from mi_bringup.conversions import message_class
from support.messages import filled

STREAM_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--stream', nargs=2, action='append', default=[], metavar=('T', 'TYPE'))
    parser.add_argument('--latched', nargs=2, action='append', default=[],
                        metavar=('T', 'TYPE'))
    parser.add_argument('--count', type=int, default=0)
    parser.add_argument('--rate', type=float, default=50.0)
    parser.add_argument('--wait', type=float, default=20.0)
    parser.add_argument('--linger', type=float, default=3600.0)
    parser.add_argument('--out', required=True)
    args = parser.parse_args()

    rclpy.init()
    node = rclpy.create_node('mi_test_publisher')
    records = []

    def send(publisher, topic: str, type_name: str, index: int) -> None:
        data = serialize_message(filled(message_class(type_name), seed=index))
        publisher.publish(data)
        records.append({'topic': topic, 'type': type_name, 'index': index, 'hex': data.hex(),
                        'time_ns': time.time_ns()})

    latched = [(node.create_publisher(message_class(y), t, LATCHED_QOS), t, y)
               for t, y in args.latched]
    streams = [(node.create_publisher(message_class(y), t, STREAM_QOS), t, y)
               for t, y in args.stream]
    for publisher, topic, type_name in latched:
        send(publisher, topic, type_name, 0)
    deadline = time.monotonic() + args.wait
    while (any(p.get_subscription_count() == 0 for p, _, _ in streams)
           and time.monotonic() < deadline):
        time.sleep(0.01)
    start = time.monotonic()
    for k in range(args.count):
        delay = start + k / args.rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for publisher, topic, type_name in streams:
            send(publisher, topic, type_name, k + 1)
    for publisher, _, _ in streams + latched:
        publisher.wait_for_all_acked(Duration(seconds=5))
    tmp = f'{args.out}.tmp'
    with open(tmp, 'w') as stream:
        stream.writelines(json.dumps(r) + '\n' for r in records)
    os.replace(tmp, args.out)
    try:
        end = time.monotonic() + args.linger
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
