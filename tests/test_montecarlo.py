"""Monte Carlo tallies (mi_lab.montecarlo): determinism over workers and resumes, pruning."""

import csv
import hashlib
import json

import numpy as np
import pytest
from distributed import Client, LocalCluster
from support.synthetic_library import synthetic_library

from mi_bringup.cli import main as mi
from mi_lab.harness import fly
from mi_lab.montecarlo import (
    LibraryFiles,
    MonteCarloError,
    MonteCarloSettings,
    code_files,
    code_version,
    fly_counted,
    is_replanning_decision,
    load_tally,
    new_tally,
    prune_random,
    prune_top,
    run_chunk,
    run_montecarlo,
    save_tally,
)
from mi_planner.clock import CountingClock
from mi_planner.connections import load_connections, save_connections
from mi_planner.hybrid_astar import HybridAStar
from mi_planner.interruption import DecisionKind
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, load_library, save_library
from mi_planner.profile import MONTECARLO
from mi_sensor.field import field_from_seed

SETTINGS = MonteCarloSettings(decisions=36, chunk_decisions=12)
SEED = 5


@pytest.fixture(scope='module')
def files(library, connections, tmp_path_factory):
    folder = tmp_path_factory.mktemp('libraries')
    save_library(folder / 'library.npz', library)
    save_connections(folder / 'connections.npz', connections)
    return LibraryFiles(str(folder / 'library.npz'), str(folder / 'connections.npz'))


@pytest.fixture(scope='module')
def reference(library, connections):
    """The chunks flown one after the other in this process, summed by hand."""
    chunks = [run_chunk(library, connections, SETTINGS, SEED, k) for k in range(SETTINGS.chunks)]
    utility = np.zeros(len(connections), np.int64)
    for chunk in chunks:
        utility[chunk.rows] += chunk.counts
    return chunks, utility


def run_on(workers, files, checkpoint=None, settings=SETTINGS, seed=SEED, progress=None):
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=False,
                      dashboard_address=':0') as cluster, Client(cluster) as client:
        return run_montecarlo(client, files, settings, seed, checkpoint, progress=progress)


def test_counting_clock_advances_a_tick_per_call():
    clock = CountingClock(0.25)
    assert [clock(), clock(), clock()] == [0.25, 0.5, 0.75]
    assert clock.calls == 3


def test_chunks_split_the_decisions_exactly():
    s = MonteCarloSettings(decisions=25, chunk_decisions=10)
    assert s.chunks == 3 and [s.quota(k) for k in range(3)] == [10, 10, 5]
    with pytest.raises(MonteCarloError):
        s.quota(3)


def test_chunks_count_their_quota_and_tally_interruptions(reference):
    chunks, utility = reference
    assert [c.decisions for c in chunks] == [12, 12, 12]
    interrupted = sum(c.interrupted for c in chunks)
    assert interrupted > 0, 'the workload must exercise connections'
    assert utility.sum() == interrupted  # one tally per successful interruption, nothing else


def test_interrupted_decision_names_its_connection_row(library, connections):
    outcome = fly_counted(field_from_seed(SEED), library, connections, MONTECARLO)
    switched = [d for d in outcome.decisions if d.kind is DecisionKind.INTERRUPTED]
    assert switched
    for d in switched:
        row = d.connection
        assert (connections.from_maneuver[row], connections.from_sample[row],
                connections.to_maneuver[row], connections.to_sample[row]) == (
            d.from_maneuver, d.from_sample, d.to_maneuver, d.to_sample)
        assert is_replanning_decision(d)
    assert all(d.connection is None for d in outcome.decisions
               if d.kind is not DecisionKind.INTERRUPTED)


def test_identical_tallies_for_one_and_two_workers(files, reference):
    chunks, utility = reference
    one = run_on(1, files)
    two = run_on(2, files)
    for tally in (one, two):
        assert tally.complete
        np.testing.assert_array_equal(tally.utility, utility)
        assert tally.counters['flights'] == sum(c.flights for c in chunks)
        assert tally.decisions == SETTINGS.decisions
    assert one.counters == two.counters


def test_resume_runs_only_the_missing_chunks(files, library, connections, reference, tmp_path):
    chunks, utility = reference
    checkpoint = tmp_path / 'checkpoint.npz'
    partial = new_tally(SETTINGS, SEED, library.library_id, connections)
    partial.add(chunks[1])  # as if the run stopped after chunk 1 finished first
    save_tally(checkpoint, partial)
    ran = []
    tally = run_on(2, files, checkpoint, progress=lambda chunk: ran.append(chunk.chunk))
    assert sorted(ran) == [0, 2]
    np.testing.assert_array_equal(tally.utility, utility)
    saved = load_tally(checkpoint)
    assert saved.complete and set(saved.chunks) == {0, 1, 2}
    np.testing.assert_array_equal(saved.utility, utility)


def test_a_longer_runs_checkpoint_serves_a_shorter_run(files, reference, tmp_path):
    chunks, utility = reference
    longer = MonteCarloSettings(decisions=60, chunk_decisions=12)
    checkpoint = tmp_path / 'checkpoint.npz'
    run_on(2, files, checkpoint, settings=longer)
    before = checkpoint.read_bytes()
    ran = []
    tally = run_on(1, files, checkpoint, progress=lambda chunk: ran.append(chunk.chunk))
    assert ran == [] and tally.complete  # the first 3 of its 5 chunks are this run
    np.testing.assert_array_equal(tally.utility, utility)
    assert load_tally(checkpoint).chunks.keys() == {0, 1, 2, 3, 4}
    assert checkpoint.read_bytes() == before  # only read


@pytest.mark.parametrize('change, named', [
    (dict(seed=SEED + 1), 'seed'),
    (dict(settings=MonteCarloSettings(decisions=36, chunk_decisions=18)),
     'settings.chunk_decisions'),
])
def test_checkpoint_of_another_run_is_refused(files, library, connections, tmp_path, change,
                                              named):
    checkpoint = tmp_path / 'checkpoint.npz'
    save_tally(checkpoint, new_tally(SETTINGS, SEED, library.library_id, connections))
    with pytest.raises(MonteCarloError, match=f'checkpoint of another run.*{named}'):
        run_on(1, files, checkpoint, **change)


def test_checkpoint_of_other_code_is_refused(files, library, connections, tmp_path):
    """A checkpoint whose chunks other planner code flew is refused in one line naming why."""
    checkpoint = tmp_path / 'checkpoint.npz'
    tally = new_tally(SETTINGS, SEED, library.library_id, connections)
    assert tally.code_version == code_version() and len(code_version()) == 16
    tally.code_version = '0123456789abcdef'  # as an older or edited planner would have written
    save_tally(checkpoint, tally)
    assert load_tally(checkpoint).code_version == '0123456789abcdef'
    with pytest.raises(MonteCarloError, match='written by other code') as error:
        run_on(1, files, checkpoint)
    assert '\n' not in str(error.value) and '0123456789abcdef' in str(error.value)
    assert code_version() in str(error.value)


def test_code_version_covers_the_planner_but_not_its_node():
    """Editing the planner's search invalidates a checkpoint; editing its ROS node does not."""
    files = {(name, path.name) for name, path in code_files()}
    assert ('mi_planner', 'hybrid_astar.py') in files
    assert ('mi_planner', 'planner_session.py') in files
    assert ('mi_lab.harness', 'harness.py') in files
    assert not any(path.endswith('_node.py') for _, path in files)


def test_skipping_unchanged_retries_is_another_run(library, connections):
    """The retry option has its own tally (fingerprint) and flies retry_interval = inf."""
    skip = MonteCarloSettings(decisions=36, chunk_decisions=12, skip_unchanged_retries=True)
    assert skip.flight_profile.replanner.retry_interval == float('inf')
    assert SETTINGS.flight_profile == SETTINGS.profile
    assert new_tally(skip, SEED, library.library_id, connections).fingerprint != \
        new_tally(SETTINGS, SEED, library.library_id, connections).fingerprint
    chunk = run_chunk(library, connections, skip, SEED, 0)
    assert chunk.decisions == 12


# sha256 of the tally file's arrays of `mi montecarlo run --decisions 2000 --seed 1` on the
# default libraries (the gentle connections at stride 5 since 2026-12-25), the rows as numbered
# in the connection library's CPU-independent order (sorted by source, t_ab, target). The code
# of e69cac5 (before the speed work of issue 15) writes the same tally on these libraries:
# `bench/montecarlo.py --no-dask --seed 1` prints "tallies identical ... True".
PINNED = {
    'chunk': 'fece8d601cd4c9020e24f9e4a47feedefb2bceff5e9798d8056aea8700052eaa',
    'offsets': 'ea99752823f646785935f660005814290d3ab0832a14161b7fe40344e4324e52',
    'rows': '2e6389ae99b75aabb8e84649dfc5ced6e0536699e3bddd418fc3d22885f77375',
    'counts': '73649d7e2be750c9d6de3bbc6fefaa94a3655b5f068d481d119ea6f4ac4f940d',
    'counters': 'c02e7d236aaff6c2fc2c77b19ed29f36b922edae5c565155b00ec6b9aa58c7d3',
}


def test_default_library_tally_is_pinned(tmp_path):
    """2,000 decisions from seed 1 on the default libraries give the pinned tally bit for bit
    (the speed work of issue 15 point 3 changed no search)."""
    if not DEFAULT_CONNECTIONS.is_file():
        pytest.skip(f'{DEFAULT_CONNECTIONS} missing: run `make setup`')
    library = load_library(DEFAULT_LIBRARY)
    connections = load_connections(DEFAULT_CONNECTIONS, library.library_id)
    settings = MonteCarloSettings(decisions=2000)
    planner = HybridAStar(library, settings.profile.search)
    tally = new_tally(settings, 1, library.library_id, connections)
    for k in range(settings.chunks):
        tally.add(run_chunk(library, connections, settings, 1, k, planner))
    save_tally(tmp_path / 'tally.npz', tally)
    data = np.load(tmp_path / 'tally.npz')
    digests = {name: hashlib.sha256(np.ascontiguousarray(data[name]).tobytes()).hexdigest()
               for name in PINNED}
    assert digests == PINNED


def test_prune_top_keeps_the_highest_utility_rows(connections):
    rng = np.random.default_rng(0)
    utility = rng.integers(0, 4, len(connections))  # many ties
    pruned = prune_top(connections, utility, 0.1)
    keep = int(round(0.1 * len(connections)))
    # brute force: sort rows by (utility desc, t_ab asc, row asc)
    ranked = sorted(range(len(connections)),
                    key=lambda k: (-utility[k], connections.t_ab[k], k))[:keep]
    expected = connections.subset(np.array(ranked))
    assert len(pruned) == keep and pruned.full_count == len(connections)
    for name in ('from_maneuver', 'from_sample', 'to_maneuver', 'to_sample', 't_ab'):
        np.testing.assert_array_equal(getattr(pruned, name), getattr(expected, name))
    np.testing.assert_array_equal(pruned.utility, utility[np.sort(ranked)])
    assert pruned.utility.min() >= np.sort(utility)[::-1][keep - 1]


def test_random_pruning_is_seeded_and_of_the_same_size(connections):
    def rows(seed):
        p = prune_random(connections, 0.1, np.random.default_rng(seed))
        return set(zip(p.from_maneuver, p.from_sample, p.to_maneuver, p.to_sample,
                       strict=True))

    assert rows(3) == rows(3) != rows(4)
    assert len(rows(3)) == len(prune_top(connections, np.zeros(len(connections)), 0.1))
    with pytest.raises(MonteCarloError):
        prune_random(connections, 0.0, np.random.default_rng(0))


@pytest.fixture(scope='module')
def scheduler():
    """Address of a running Dask scheduler (in-process workers), as --scheduler takes it."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=':0') as cluster:
        yield cluster.scheduler_address


def test_run_flies_the_profile_it_is_given(files, scheduler, tmp_path):
    """`--profile` sets the tally's flight profile, which is part of its identity."""
    tallies = []
    for profile in ('montecarlo', 'agile'):
        out = tmp_path / f'{profile}.npz'
        assert mi(['montecarlo', 'run', '--decisions', '12', '--chunk-decisions', '12',
                   '--seed', str(SEED), '--scheduler', scheduler, '--library', files.library,
                   '--connections', files.connections, '--profile', profile,
                   '--out', str(out)]) == 0
        tallies.append(load_tally(out))
    assert [t.settings['profile']['name'] for t in tallies] == ['montecarlo', 'agile']
    assert tallies[1].settings['profile']['search']['heuristic_weight'] == 6.0
    assert tallies[0].fingerprint != tallies[1].fingerprint


def test_pruned_file_loads_and_flies(files, library, connections, scheduler, tmp_path):
    tally_file = tmp_path / 'tally.npz'
    pruned_file = tmp_path / 'pruned.npz'
    assert mi(['montecarlo', 'run', '--decisions', '24', '--chunk-decisions', '12', '--seed',
               str(SEED), '--scheduler', scheduler, '--library', files.library,
               '--connections', files.connections, '--out', str(tally_file)]) == 0
    tally = load_tally(tally_file)
    assert tally.complete and tally.decisions == 24 and tally.utility.sum() > 0
    assert mi(['montecarlo', 'prune', '--tally', str(tally_file), '--fraction', '0.2',
               '--library', files.library, '--connections', files.connections,
               '--out', str(pruned_file)]) == 0
    pruned = load_connections(pruned_file, library.library_id)
    assert len(pruned) == int(round(0.2 * len(connections)))
    assert pruned.utility.sum() == tally.utility.sum()  # every used row is among the kept
    outcome = fly(field_from_seed(SEED), library, pruned, clock=CountingClock(3e-5))
    assert outcome.reason in ('goal', 'collision', 'plan ran out', 'time limit')
    used = [d.connection for d in outcome.decisions if d.kind is DecisionKind.INTERRUPTED]
    assert all(0 <= row < len(pruned) for row in used)
    # a pruned library is not pruned again
    with pytest.raises(MonteCarloError, match='full connection library'):
        prune_top(pruned, pruned.utility, 0.5)


def test_experiment_writes_pass_rates(files, scheduler, tmp_path, capsys):
    tally_file = tmp_path / 'tally.npz'
    out = tmp_path / 'results'
    common = ['--library', files.library, '--connections', files.connections,
              '--scheduler', scheduler]
    assert mi(['montecarlo', 'run', '--decisions', '24', '--chunk-decisions', '12', '--seed',
               str(SEED), '--out', str(tally_file)] + common) == 0
    assert mi(['montecarlo', 'experiment', '--tally', str(tally_file), '--fields', '3',
               '--sizes', '2', '--connections-min', '3', '--fraction-max', '0.2',
               '--random-seeds', '1', '2', '--first-seed', '1', '--out-dir', str(out)]
              + common) == 0
    summary_json = json.loads((out / 'summary.json').read_text())
    # a tally flown with another profile is refused, naming both, before any flight
    assert mi(['montecarlo', 'experiment', '--tally', str(tally_file), '--fields', '3',
               '--profile', 'agile', '--out-dir', str(tmp_path / 'other')] + common) == 2
    assert "flown with profile 'montecarlo', this experiment flies 'agile'" in \
        capsys.readouterr().err
    assert not (tmp_path / 'other').exists()
    out = out / 'library'  # the report folder is named after the primitive library
    rows = list(csv.DictReader((out / 'pass_rates.csv').open()))
    total = len(load_connections(files.connections))
    top = round(0.2 * total)
    assert [(r['library'], r['random_seed'], r['connections']) for r in rows] == [
        ('full', '0', str(total)), ('none', '0', '0'),
        ('mc', '0', '3'), ('random', '1', '3'), ('random', '2', '3'),
        ('mc', '0', str(top)), ('random', '1', str(top)), ('random', '2', str(top))]
    entry = summary_json['libraries']['library']
    assert entry['connections_total'] == total and entry['fields'] == 3
    # pass rates in % to 10 significant digits, without float noise (100 * 0.14 is 14)
    for kind, key in (('full', 'full_pass'), ('none', 'none_pass')):
        passed = next(int(r['passed']) for r in rows if r['library'] == kind)
        assert repr(entry[key]) == repr(float(f'{100 * passed / 3:.10g}'))
    assert [s['connections'] for s in entry['sizes']] == [3, top]
    for s in entry['sizes']:  # the random curve is the mean of its seeds
        assert s['random_pass'] == pytest.approx(np.mean(list(s['random_pass_by_seed'].values())))
    flights = list(csv.DictReader((out / 'flights.csv').open()))
    assert len(flights) == 8 * 3
    for r in rows:  # pass rates are the per-flight passes
        mine = [int(f['passed']) for f in flights if f['library'] == r['library']
                and f['random_seed'] == r['random_seed'] and f['percent'] == r['percent']]
        assert len(mine) == 3 and int(r['passed']) == sum(mine)
    # the full library flies exactly as harness.fly with the counting clock
    full = [f for f in flights if f['library'] == 'full']
    library, connections = synthetic_library(), load_connections(files.connections)
    for f in full:
        outcome = fly_counted(field_from_seed(int(f['field_seed'])), library, connections,
                              MONTECARLO)
        assert int(f['passed']) == outcome.success
    assert (out / 'pass_rate.png').stat().st_size > 10_000
    assert (out / 'montecarlo_flight.png').stat().st_size > 10_000  # Fig. 6, left
    summary = (out / 'summary.md').read_text()
    assert 'Target: MC-pruned library' in summary and 'montecarlo_flight.png' in summary
