"""FDM speed: steps/s and real-time factor at 100 Hz, ours in-process beside JSBSim (c172x and
the Drift exported from DriftParams, issue 17).

Run: .venv/bin/python bench/fdm_speed.py [--seconds S]
Targets (issue 3 point 8): in-process >= 500x real time at 100 Hz and at least JSBSim's steps/s;
with moderate Dryden turbulence and a 6 m/s crosswind (mi_fdm.air) >= 300x (issue 14 point 9);
the FDM node + controller node lockstep loop over DDS >= 5x real time. Also the cost of the FDM
node's checkpoints (`checkpoint`, every state): in-process per write, and the lockstep loop with
them on beside the same loop without (two runs of each, in turn).
Each measurement excludes a warm-up (numba compilation or JSBSim initialisation, plus a few
simulated seconds) and then times a wall-clock window of about --seconds.
"""

import argparse
import time

import numpy as np

from mi_fdm.air import Air, AirSettings
from mi_fdm.simulator import Simulator, fly
from mi_fdm.trim import trim

RATE = 100.0  # [Hz]
DT = 1.0 / RATE


MODERATE_AIR = AirSettings(turbulence='moderate', wind_ned=(0.0, 6.0, 0.0), altitude=100.0)


def simulator_step(seconds: float, air: AirSettings | None = None) -> float:
    """Steps/s of Simulator.step() called from Python with fixed controls at the 22 m/s trim;
    `air`: in that air (seed 0), the turbulence stream generated as the steps go."""
    t = trim(22.0)
    sim = Simulator(dt=DT, air=None if air is None else Air.from_seed(air, DT, 0))
    sim.reset(t.state, t.controls)
    command = t.controls.copy()
    for _ in range(500):  # warm-up: 5 simulated seconds
        sim.step(command)
    # open loop in turbulence the trim wanders off: restart every 20 simulated seconds (each
    # restart re-reads the stream from step 0, regenerating its first block)
    steps, chunk = 0, 10_000 if air is None else 2_000
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        sim.reset(t.state, t.controls)
        for _ in range(chunk):
            sim.step(command)
        steps += chunk
    return steps / (time.perf_counter() - start)


def checkpointed_step(seconds: float) -> tuple[float, float]:
    """Steps/s of Simulator.step() plus a checkpoint written after every step as the FDM node
    writes it (mi_fdm.checkpoint.save_checkpoint); and the checkpoint write alone [s]."""
    import tempfile
    from pathlib import Path

    from mi_fdm.checkpoint import FdmCheckpoint, save_checkpoint

    t = trim(22.0)
    sim = Simulator(dt=DT)
    sim.reset(t.state, t.controls)
    command = t.controls.copy()
    identity = {'fdm_hash': 'x' * 64, 'rate_hz': RATE, 'initial_airspeed': 22.0}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'fdm.checkpoint'
        steps, writing = 0, 0.0
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            sim.step(command)
            steps += 1
            before = time.perf_counter()
            save_checkpoint(path, FdmCheckpoint(
                identity=identity, step=sim.step_index, state=sim.state, controls=sim.controls,
                clamped_count=sim.clamped_count, command=command, any_command=True,
                last_command_step=sim.step_index - 1, last_command_ns=-1,
                commanded_step=sim.step_index - 1, phase='commanded'), overwrite=True)
            writing += time.perf_counter() - before
        return steps / (time.perf_counter() - start), writing / steps


def batch(seconds: float) -> float:
    """Steps/s of `fly` (one numba call for a whole open-loop sequence of 60 s at 100 Hz)."""
    t = trim(22.0)
    commands = np.tile(t.controls, (6000, 1))
    fly(t.state, t.controls, commands[:500])  # warm-up
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        fly(t.state, t.controls, commands)
        steps += len(commands)
    return steps / (time.perf_counter() - start)


def jsbsim_c172x(seconds: float) -> float:
    """Steps/s of JSBSim's c172x trimmed level at 100 kt, dt 1/100 s, no real-time pacing."""
    import jsbsim

    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    if not fdm.load_model('c172x'):
        raise RuntimeError('JSBSim could not load c172x')
    fdm.set_dt(DT)
    fdm['ic/h-sl-ft'] = 3000.0
    fdm['ic/vc-kts'] = 100.0
    fdm['ic/psi-true-deg'] = 0.0
    fdm.run_ic()
    fdm['propulsion/set-running'] = -1
    fdm['fcs/mixture-cmd-norm'] = 1.0
    fdm['simulation/do_simple_trim'] = 1  # steady level flight, like our trim case
    for _ in range(500):  # warm-up: 5 simulated seconds
        fdm.run()
    steps, chunk = 0, 1000
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(chunk):
            fdm.run()
        steps += chunk
    return steps / (time.perf_counter() - start)


def jsbsim_drift(seconds: float, substeps: int | None = None) -> float:
    """Steps/s of the Drift exported from DriftParams (`mi fdm export-jsbsim`) in JSBSim at its
    22 m/s trim. substeps None: FGFDMExec.run() at dt 1/100 s with JSBSim's default integrators,
    as the c172x row; else mi_fdm.jsbsim_backend.JsbsimSimulator.step() (our actuators, then
    `substeps` JSBSim steps of dt / substeps, Adams-Bashforth 3), what the backend flies."""
    from mi_fdm.fdm_check import trim_jsbsim
    from mi_fdm.jsbsim_backend import JsbsimSimulator

    sim = JsbsimSimulator(dt=DT, substeps=10 if substeps is None else substeps)
    state, controls = trim_jsbsim(sim, 22.0)
    sim.reset(state, controls)
    if substeps is None:
        fdm = sim._fdm  # the bare engine: same aircraft, state and controls
        fdm.set_dt(DT)
        for name in ('rate/rotational', 'rate/translational', 'position/rotational',
                     'position/translational'):  # JSBSim's defaults, as for c172x
            fdm[f'simulation/integrator/{name}'] = {'rate/translational': 3,
                                                     'position/translational': 4}.get(name, 1)
        advance = fdm.run
    else:
        def advance() -> None:
            sim.step(controls)
    for _ in range(500):  # warm-up: 5 simulated seconds
        advance()
    steps, chunk = 0, 1000
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        if substeps is not None:
            sim.reset(state, controls)
        for _ in range(chunk):
            advance()
        steps += chunk
    return steps / (time.perf_counter() - start)


def dds_lockstep(steps: int, checkpoint: bool = False) -> float:
    """Steps/s of the FDM node and the controller node in lockstep over DDS (two processes).

    The FDM integrates step k+1 only once the controller's command for state k has arrived;
    the bench listens to the state stream (best effort, keep last 1) in a third process and
    times the steps after the first 200 (start-up and discovery excluded). `checkpoint`: the FDM
    writes a checkpoint of every state (a temporary file).
    """
    import os
    import tempfile

    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    from mi_bringup.launcher import GraphLaunch, Launcher, graph_processes
    from mi_interfaces.msg import AircraftState

    os.environ['ROS_DOMAIN_ID'] = str(100 + os.getpid() % 100)  # private to this run
    seen: list[tuple[int, float]] = []
    with tempfile.TemporaryDirectory() as logs:
        overrides = ('fdm.pacing=lockstep', f'fdm.max_steps={steps}') + (
            (f'fdm.checkpoint={logs}/fdm.checkpoint',) if checkpoint else ())
        launch = GraphLaunch(nodes=('fdm', 'controller'), overrides=overrides)
        with Launcher(graph_processes(launch), logs):
            rclpy.init()
            node = rclpy.create_node('fdm_speed_bench')
            node.create_subscription(AircraftState, 'aircraft/state',
                                     lambda m: seen.append((m.step, time.perf_counter())),
                                     qos_profile_sensor_data)
            deadline = time.monotonic() + 120 + steps / 100
            while (not seen or seen[-1][0] < steps) and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
            node.destroy_node()
            rclpy.shutdown()
    first = next((s, t) for s, t in seen if s >= 200)
    last = seen[-1]
    if last[0] < steps:
        raise RuntimeError(f'the lockstep loop reached step {last[0]} of {steps} only')
    return (last[0] - first[0]) / (last[1] - first[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=3.0, help='timing window per case [s]')
    parser.add_argument('--lockstep-steps', type=int, default=3000,
                        help='steps of the two-node DDS lockstep loop')
    args = parser.parse_args()
    results = {
        'mi_fdm Simulator.step() from Python': simulator_step(args.seconds),
        '  the same, moderate turbulence + wind': simulator_step(args.seconds, MODERATE_AIR),
        'mi_fdm fly() batch (numba)': batch(args.seconds),
        'JSBSim c172x FGFDMExec.run()': jsbsim_c172x(args.seconds),
        'JSBSim mi_drift FGFDMExec.run()': jsbsim_drift(args.seconds),
        'JsbsimSimulator.step() (10 x 1 ms)': jsbsim_drift(args.seconds, substeps=10),
    }
    reference = results['JSBSim c172x FGFDMExec.run()']
    print(f'FDM speed at {RATE:g} Hz (dt {DT:g} s), {args.seconds:g} s timing window per case')
    print(f'{"case":40} {"steps/s":>12} {"x real time":>12} {"/ JSBSim":>9}')
    for name, rate in results.items():
        print(f'{name:40} {rate:12,.0f} {rate / RATE:12,.0f} {rate / reference:9.2f}')
    checkpointed, write = checkpointed_step(args.seconds)
    print(f'{"Simulator.step() + checkpoint every step":40} {checkpointed:12,.0f} '
          f'{checkpointed / RATE:12,.0f} {checkpointed / reference:9.2f}')
    # with and without checkpoints in turn, twice: on a loaded machine one pair is mostly noise
    pairs = [(dds_lockstep(args.lockstep_steps), dds_lockstep(args.lockstep_steps, True))
             for _ in range(2)]
    loop = sum(a for a, _ in pairs) / len(pairs)
    loop_checkpointed = sum(b for _, b in pairs) / len(pairs)
    print(f'{"FDM node + controller node, DDS lockstep":40} {loop:12,.0f} {loop / RATE:12,.1f} '
          f'{loop / reference:9.2f}')
    print(f'{"  the same, checkpoint every state":40} {loop_checkpointed:12,.0f} '
          f'{loop_checkpointed / RATE:12,.1f} {loop_checkpointed / reference:9.2f}')
    print(f'checkpoint write: {write * 1e6:.0f} us; lockstep loop with checkpoints at '
          f'{loop_checkpointed / loop:.0%} of the loop without (pairs: '
          + ', '.join(f'{a:.0f}/{b:.0f}' for a, b in pairs) + ' steps/s)')
    step = results['mi_fdm Simulator.step() from Python']
    turbulent = results['  the same, moderate turbulence + wind']
    print(f'targets: in-process >= 500x real time: {"met" if step / RATE >= 500 else "NOT met"}; '
          f'in moderate turbulence >= 300x: {"met" if turbulent / RATE >= 300 else "NOT met"}; '
          f'>= JSBSim: {"met" if step >= reference else "NOT met"}; two-node lockstep >= 5x '
          f'real time: {"met" if loop / RATE >= 5 else "NOT met"}')


if __name__ == '__main__':
    main()
