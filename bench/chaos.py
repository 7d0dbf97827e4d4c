"""Chaos: flights in which one node is SIGKILLed mid-flight and respawned by `mi run`'s launcher.

For each of `--flights` development field seeds (drawn from 0-99 with `--seed`), the seed is
flown once unkilled (`mi run`, lockstep, default profile), then again while one node chosen at
random (fdm, sensor, planner or controller) is SIGKILLed at a random step (uniform in
200-2500: 2-25 s of sim time, within every flight of these fields that does not hit an obstacle
early). `mi run` respawns it (the FDM resumes from its checkpoint in the
run directory). Every flight's outcome is printed beside the unkilled one; a flight "holds" when
it ends as unkilled: crossed stays crossed, and no collision that the unkilled flight had not.
Target (issue 16 point 5): at least 19 of 20 hold. Each `mi run` takes a free ROS domain of its
own, so `--jobs 2` flies two at once (a seed's unkilled and killed flight side by side).
Exit status 0 when the target is met.

    .venv/bin/python bench/chaos.py                    # 20 flights, 40 runs (1-2 h here)
    .venv/bin/python bench/chaos.py --flights 3 --seed 1 --jobs 2

The kill step is found from the FDM's checkpoint file in the run directory (written before each
state is published), the node's pid among the `mi run` process' children.
"""

import argparse
import concurrent.futures
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
NODES = {'fdm': 'mi_fdm_node', 'sensor': 'mi_sensor_node', 'planner': 'mi_planner_node',
         'controller': 'mi_controller_node'}
CHECKPOINT = 'fdm.checkpoint'  # mi_bringup.run_commands.CHECKPOINT
_STEP = re.compile(rb'"step":(\d+)')


def _env() -> dict[str, str]:
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env.pop('ROS_DOMAIN_ID', None)  # each run leases a free domain
    return env


def _checkpoint_step(run_dir: Path) -> int:
    for path in (run_dir / CHECKPOINT, run_dir / f'{CHECKPOINT}.new'):
        try:
            match = _STEP.search(path.read_bytes())
        except OSError:
            continue
        if match:
            return int(match.group(1))
    return -1


def _child_pid(parent: int, executable: str) -> int | None:
    try:
        children = Path(f'/proc/{parent}/task/{parent}/children').read_text().split()
    except OSError:
        return None
    for pid in children:
        try:
            argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        # the executable itself (python <exe> after the venv's re-exec), not a parameter
        # that names a node (the FDM's lockstep_acks)
        if any(Path(a.decode(errors='replace')).name == executable for a in argv[:2]):
            return int(pid)
    return None


def fly(seed: int, bags: Path, name: str, kill: tuple[str, int] | None = None,
        max_time: float = 90.0) -> dict:
    """One `mi run`; with `kill` = (node, step), SIGKILL that node once state `step` is out.
    Returns summary.json plus 'killed_at' (the step seen at the kill) and 'status'."""
    log = bags / f'{name}.out'
    bags.mkdir(parents=True, exist_ok=True)
    with open(log, 'w') as out:
        process = subprocess.Popen(
            [sys.executable, '-m', 'mi_bringup.cli', 'run', '--field-seed', str(seed),
             '--bags-dir', str(bags), '--name', name, '--max-time', str(max_time)],
            stdout=out, stderr=subprocess.STDOUT, env=_env(), cwd=ROOT)
    killed_at = None
    try:
        run_dir = None
        while kill is not None and process.poll() is None and killed_at is None:
            if run_dir is None:
                match = re.search(r'run directory (\S+)$', log.read_text(), re.MULTILINE)
                run_dir = Path(match.group(1)) if match else None
            elif _checkpoint_step(run_dir) >= kill[1]:
                pid = _child_pid(process.pid, NODES[kill[0]])
                if pid is not None:
                    killed_at = _checkpoint_step(run_dir)
                    os.kill(pid, signal.SIGKILL)
            time.sleep(0.01)
        status = process.wait(timeout=3600)
    finally:
        if process.poll() is None:
            process.kill()
    text = log.read_text()
    match = re.search(r'^mi run: summary: \S+ \((\S+)\)$', text, re.MULTILINE)
    if not match:
        return {'status': status, 'killed_at': killed_at, 'outcome': None, 'run': {},
                'tail': text.strip().splitlines()[-3:]}
    summary = json.loads(Path(match.group(1)).read_text())
    return dict(summary, status=status, killed_at=killed_at)


def _describe(result: dict) -> str:
    outcome = result['outcome']
    if outcome is None:
        return f'FAILED (status {result["status"]}: {" | ".join(result["tail"])})'
    hit = f', hit {outcome["collided_with"]}' if outcome['collided_with'] else ''
    return (f'{outcome["reason"]:<10} {outcome["distance"]:7.1f} m, '
            f'{outcome["interruptions"]} int.{hit}')


def holds(base: dict, chaos: dict) -> bool:
    """Ends as unkilled: crossed stays crossed, no collision the unkilled flight had not."""
    a, b = base['outcome'], chaos['outcome']
    if a is None or b is None:
        return False
    return (b['crossed'] or not a['crossed']) and set(b['collided_with']) <= set(
        a['collided_with'])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--flights', type=int, default=20)
    parser.add_argument('--seed', type=int, default=0, help='seed of the draws')
    parser.add_argument('--bags-dir', default='', metavar='DIR',
                        help='where the runs go (default: a temporary directory)')
    parser.add_argument('--max-time', type=float, default=90.0, metavar='S')
    parser.add_argument('--jobs', type=int, default=1, help='runs at once (default 1)')
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    seeds = sorted(int(s) for s in rng.choice(100, size=args.flights, replace=False))
    victims = [str(v) for v in rng.choice(list(NODES), size=args.flights)]
    steps = [int(k) for k in rng.integers(200, 2501, size=args.flights)]
    bags = Path(args.bags_dir or tempfile.mkdtemp(prefix='mi-chaos-'))
    print(f'chaos: {args.flights} flights, field seeds {seeds}; runs in {bags}', flush=True)
    print(f'{"seed":>4}  {"killed at step":<16} {"respawns":<9} {"unkilled":<34} '
          f'{"killed":<34} holds', flush=True)
    held = kills = 0
    started = time.monotonic()
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.jobs))
    flights = [(seed, victim, step,
                pool.submit(fly, seed, bags, f'base{seed}', None, args.max_time),
                pool.submit(fly, seed, bags, f'kill{seed}', (victim, step), args.max_time))
               for seed, victim, step in zip(seeds, victims, steps, strict=True)]
    for seed, victim, _, base_future, chaos_future in flights:
        base, chaos = base_future.result(), chaos_future.result()
        ok = holds(base, chaos)
        held += ok
        kills += chaos['killed_at'] is not None
        respawns = sum(chaos['run'].get('respawns', {}).values())
        at = '-' if chaos['killed_at'] is None else str(chaos['killed_at'])
        print(f'{seed:>4}  {victim:<10} {at:>5} {respawns:<9} {_describe(base):<34} '
              f'{_describe(chaos):<34} {"yes" if ok else "NO"}', flush=True)
    print(f'chaos: {held} of {args.flights} flights end as unkilled (target: at least '
          f'{args.flights - args.flights // 20}); {kills} kills done (a flight over before its '
          f'kill step has none); {time.monotonic() - started:.0f} s wall', flush=True)
    return 0 if held >= args.flights - args.flights // 20 else 1


if __name__ == '__main__':
    sys.exit(main())
