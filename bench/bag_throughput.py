"""Sustained AircraftState rate that `mi bag record` keeps with zero loss, and the loss at 2x.

For each rate step a fresh recorder process (`mi bag record --topics /state`) and a publisher
process (this file with --publish: reliable, volatile, --depth 100, one pre-serialized
AircraftState, absolute schedule) run for STEP seconds; the bag's message count is compared with
the count the publisher sent. After RATES the rate doubles until a step loses messages or the
publisher falls short of its target; the zero-loss rate is the last step before that, and one
more step runs at twice it.

    .venv/bin/python bench/bag_throughput.py [--step-seconds 3] [--rates 100 200 ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))

from support.graph import Graph, graph_session  # noqa: E402

from mi_bringup.bag_io import read_info  # noqa: E402

RATES = (100, 500, 1000, 2000, 5000, 10000, 20000)  # [Hz]
TOPIC = '/state'
MAX_RATE = 400_000  # [Hz] end of the doubling after RATES
PUBLISHER_SHORTFALL = 0.95  # a step whose publisher reached less than this is not counted


def publish(rate: float, seconds: float, depth: int) -> None:
    """Publisher process: AircraftState bytes at `rate` [Hz] for `seconds`; prints the counts."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    from mi_interfaces.msg import AircraftState

    rclpy.init()
    node = rclpy.create_node('mi_bench_publisher')
    publisher = node.create_publisher(
        AircraftState, TOPIC, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))
    data = serialize_message(AircraftState(child_frame_id='base_link', airspeed=22.0))
    deadline = time.monotonic() + 20.0
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    sent, start = 0, time.monotonic()
    total = int(rate * seconds)
    while sent < total:
        due = min(int((time.monotonic() - start) * rate) + 1, total)
        while sent < due:
            publisher.publish(data)
            sent += 1
        time.sleep(0.0005)
    elapsed = time.monotonic() - start
    acked = publisher.wait_for_all_acked(Duration(seconds=10))
    print(json.dumps({'sent': sent, 'seconds': elapsed, 'acked': acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def run_step(graph: Graph, bag: Path, rate: float, seconds: float,
             depth: int) -> tuple[int, int, float]:
    """(sent, recorded, achieved publish rate [Hz]) of one step, recorded into `bag`."""
    recorder = graph.start(graph.mi('bag', 'record', str(bag), '--topics', TOPIC),
                           f'recorder_{bag.name}')
    publisher = graph.start(
        [sys.executable, __file__, '--publish', str(rate), str(seconds), str(depth)],
        f'publisher_{bag.name}')
    if publisher.wait(seconds + 60) != 0:
        raise RuntimeError(publisher.describe())
    result = json.loads(publisher.stdout().strip().splitlines()[-1])
    if recorder.stop(timeout=30) != 0:
        raise RuntimeError(recorder.describe())
    return result['sent'], read_info(bag).message_count, result['sent'] / result['seconds']


def _ramp(rates: list[float]):
    """The given rates [Hz], then doubling the last one until MAX_RATE."""
    yield from rates
    rate = rates[-1]
    while rate * 2 <= MAX_RATE:
        rate *= 2
        yield rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+', default=RATES, metavar='HZ')
    parser.add_argument('--step-seconds', type=float, default=3.0, metavar='S')
    parser.add_argument('--depth', type=int, default=100, metavar='N',
                        help='publisher history depth (reliable keep-last), default 100')
    parser.add_argument('--publish', type=float, nargs=3, metavar=('HZ', 'S', 'DEPTH'),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        rate, seconds, depth = args.publish
        publish(rate, seconds, int(depth))
        return

    rows = []
    zero_loss, limited = 0.0, False
    with tempfile.TemporaryDirectory() as tmp, graph_session(Path(tmp) / 'logs') as graph:
        def step(rate: float) -> tuple[int, float]:
            sent, recorded, achieved = run_step(graph, Path(tmp) / f'bag_{len(rows)}', rate,
                                                args.step_seconds, args.depth)
            rows.append((rate, achieved, sent, recorded, sent - recorded))
            print(f'{rate:.0f} Hz: sent {sent}, recorded {recorded}', file=sys.stderr)
            return sent - recorded, achieved

        for rate in _ramp(list(args.rates)):
            lost, achieved = step(rate)
            if lost:
                break
            if achieved < PUBLISHER_SHORTFALL * rate:
                limited = True  # one Python publisher cannot go faster
                break
            zero_loss = rate
        if zero_loss and not limited:
            step(2 * zero_loss)

    print(f'{"target Hz":>10} {"achieved Hz":>12} {"sent":>8} {"recorded":>9} {"lost":>7} '
          f'{"loss %":>7}')
    for rate, achieved, sent, recorded, lost in rows:
        print(f'{rate:>10.0f} {achieved:>12.0f} {sent:>8d} {recorded:>9d} {lost:>7d} '
              f'{100 * lost / max(sent, 1):>7.2f}')
    print(f'sustained zero-loss AircraftState rate: {zero_loss:.0f} Hz '
          f'(steps of {args.step_seconds:g} s, publisher depth {args.depth})')
    if limited:
        print(f'the publisher could not reach {rows[-1][0]:.0f} Hz (sent at '
              f'{rows[-1][1]:.0f} Hz, lost {rows[-1][4]}): the recorder was not the limit')
    elif zero_loss:
        rate, _, sent, _, lost = rows[-1]
        print(f'loss at 2x ({rate:.0f} Hz): {lost} of {sent} ({100 * lost / max(sent, 1):.2f} %)')


if __name__ == '__main__':
    main()
