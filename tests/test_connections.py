"""Eq. 1 connection search, splice and connection file (connections, connection_search)."""

import itertools
import json
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.connections_fixtures import make_library, make_trims, stand_in_settle

from mi_bringup import cli
from mi_common.npz_format import write_npz
from mi_lab.connection_search import (
    brute_force_pairs,
    connection_counts,
    count_bound,
    find_connections,
    indexed_pairs,
    sample_points,
    streamed_pairs,
)
from mi_lab.weights import measure_weights
from mi_planner.connections import (
    ConnectionLibrary,
    ConnectionSettings,
    from_pairs,
    load_connections,
    save_connections,
    splice,
    splice_many,
)
from mi_planner.errors import LibraryError
from mi_planner.library import (
    KIND_MANEUVER,
    PSI,
    Library,
    Maneuver,
    place,
    rotate_z,
    save_library,
)

WEIGHTS = measure_weights(stand_in_settle, source='stand-in', criterion='test stand-in')


@pytest.fixture(scope='module')
def library() -> Library:
    return make_library(trims=4, maneuvers=14, sample_period=0.1, seed=3)


@pytest.fixture(scope='module')
def connections(library) -> ConnectionLibrary:
    return find_connections(library, WEIGHTS)


def hand_library(states: list[np.ndarray], headings: list[np.ndarray] | None = None) -> Library:
    """Maneuvers with the given eq. 1 states (N, 9); straight paths, psi from `headings`."""
    maneuvers = []
    for k, state in enumerate(states):
        n = len(state)
        heading = np.zeros(n) if headings is None else headings[k]
        state = np.array(state, float)
        state[:, PSI] = heading
        position = np.column_stack([np.arange(n) * 2.0, np.full(n, k * 10.0), np.zeros(n)])
        maneuvers.append(Maneuver(id=k, name=f'm{k}', kind=KIND_MANEUVER, start_trim=0,
                                  end_trim=0, time=np.arange(n) * 0.1, position=position,
                                  heading=heading, state=state, controls=np.zeros((n, 4))))
    return Library(trims=make_trims(1), maneuvers=tuple(maneuvers), sample_period=0.1,
                   fdm_hash='hand', generator_version='test')


def python_reference(library: Library, threshold: float, literal: bool) -> dict:
    """Every connection by a double loop over samples with np.linalg.norm: {(a, i, b, j): t}."""
    w = WEIGHTS.w
    found = {}
    for ma, mb in itertools.permutations(library.maneuvers, 2):
        for i, j in itertools.product(range(ma.samples), range(mb.samples)):
            d = ma.state[i] - mb.state[j]
            d[PSI] = (d[PSI] + np.pi) % (2 * np.pi) - np.pi if literal else 0.0
            t = np.linalg.norm(w * d)
            if t < threshold:
                found[(ma.id, i, mb.id, j)] = t
    return found


def as_dict(c: ConnectionLibrary) -> dict:
    return {(int(a), int(i), int(b), int(j)): float(t) for a, i, b, j, t in
            zip(c.from_maneuver, c.from_sample, c.to_maneuver, c.to_sample, c.t_ab, strict=True)}


@pytest.mark.parametrize('literal', [False, True])
def test_indexed_search_equals_brute_force(library, literal):
    s = ConnectionSettings(literal=literal)
    points = sample_points(library, s.stride)
    indexed = indexed_pairs(points, WEIGHTS, s)
    brute = brute_force_pairs(points, WEIGHTS, s, chunk_elements=5000)  # many chunks
    assert len(indexed) > 100
    a, b = indexed.keys(points), brute.keys(points)
    assert len(np.unique(a)) == len(a)
    assert set(a.tolist()) == set(b.tolist())
    np.testing.assert_array_equal(indexed.t_ab[np.argsort(a)], brute.t_ab[np.argsort(b)])


@pytest.mark.parametrize('threshold', [2.5, 0.5])
def test_streamed_search_equals_the_indexed_one(library, threshold):
    """Same pairs, same t_ab bit for bit, same layout (p -> q half, then q -> p)."""
    s = ConnectionSettings(threshold=threshold)
    points = sample_points(library, s.stride)
    indexed = indexed_pairs(points, WEIGHTS, s)
    streamed = streamed_pairs(points, WEIGHTS, s)
    assert len(streamed) == len(indexed) > 100
    a, b = indexed.keys(points), streamed.keys(points)
    np.testing.assert_array_equal(np.sort(a), np.sort(b))
    np.testing.assert_array_equal(indexed.t_ab[np.argsort(a)], streamed.t_ab[np.argsort(b)])
    half = len(streamed) // 2
    np.testing.assert_array_equal(streamed.source[:half], streamed.target[half:])
    assert (streamed.source[:half] < streamed.target[:half]).all()
    with pytest.raises(LibraryError, match='literal'):
        streamed_pairs(points, WEIGHTS, ConnectionSettings(literal=True))


@pytest.mark.parametrize('literal', [False, True])
def test_search_equals_a_double_loop_reference(literal):
    lib = make_library(trims=3, maneuvers=4, sample_period=0.25, duration=(2.0, 3.0), seed=5)
    reference = python_reference(lib, 2.5, literal)
    found = as_dict(find_connections(lib, WEIGHTS, ConnectionSettings(literal=literal)))
    assert len(reference) > 20
    assert found.keys() == reference.keys()
    np.testing.assert_allclose([found[k] for k in reference], list(reference.values()),
                               rtol=1e-6)


def test_threshold_is_respected_and_tighter_thresholds_give_subsets(library, connections):
    assert np.all(connections.t_ab < 2.5)
    tight = find_connections(library, WEIGHTS, ConnectionSettings(threshold=1.0))
    assert 0 < len(tight) < len(connections)
    assert np.all(tight.t_ab < 1.0)
    full = as_dict(connections)
    assert as_dict(tight) == {k: t for k, t in full.items() if t < 1.0}


def test_a_search_that_would_find_too_many_is_refused_before_it_runs(library, connections):
    bound = count_bound(sample_points(library), WEIGHTS, ConnectionSettings())
    assert len(connections) <= bound
    with pytest.raises(LibraryError, match=f'up to {bound} connections .* limit of 100'):
        find_connections(library, WEIGHTS, max_connections=100)


@pytest.mark.parametrize('literal', [False, True])
def test_connection_counts_match_the_searches(library, literal):
    thresholds = np.array([0.5, 1.0, 2.5])
    counts = connection_counts(sample_points(library), WEIGHTS, thresholds, literal)
    found = [len(find_connections(library, WEIGHTS, ConnectionSettings(threshold=t,
                                                                       literal=literal)))
             for t in thresholds]
    np.testing.assert_array_equal(counts, found)


def test_stored_t_ab_stays_below_the_threshold_after_float32_rounding():
    base = np.tile(make_trims(1)[0].x9, (1, 1))
    near = base.copy()
    near[0, 5] += (2.5 - 1e-9) / WEIGHTS.w[5]  # a speed difference with t_ab just below 2.5 s
    c = find_connections(hand_library([base, near]), WEIGHTS)
    assert len(c) == 2 and c.t_ab.dtype == np.float32
    assert np.all(c.t_ab < 2.5) and np.all(c.t_ab > 2.4999)


def test_no_connection_within_one_maneuver_and_both_directions_present(connections):
    c = connections
    assert not np.any(c.from_maneuver == c.to_maneuver)
    forward = as_dict(c)
    assert all(forward[(b, j, a, i)] == t for (a, i, b, j), t in forward.items())


def test_connections_are_sorted_and_leaving_finds_them(library, connections):
    c = connections
    key = np.lexsort((c.t_ab, c.from_sample, c.from_maneuver))
    np.testing.assert_array_equal(key, np.arange(len(c)))
    rows = c.leaving(2, from_sample=5)
    expected = np.flatnonzero((c.from_maneuver == 2) & (c.from_sample >= 5))
    np.testing.assert_array_equal(rows, expected)
    assert len(rows) > 0


@pytest.mark.parametrize('literal', [False, True])
@pytest.mark.parametrize('brute_force', [False, True])
def test_connections_are_the_same_whatever_the_block_size(library, literal, brute_force):
    """One source sample per block, blocks of uneven size, or one block: the same arrays."""
    s = ConnectionSettings(literal=literal)
    n = len(sample_points(library, s.stride))
    one_block = find_connections(library, WEIGHTS, s, brute_force, block_pairs=n * n)
    assert len(one_block) > 100
    for block_pairs in (1, 37 * n):
        blocked = find_connections(library, WEIGHTS, s, brute_force, block_pairs=block_pairs)
        for name in ('from_maneuver', 'from_sample', 'to_maneuver', 'to_sample', 't_ab',
                     'translation', 'yaw', 'utility'):
            np.testing.assert_array_equal(getattr(blocked, name), getattr(one_block, name))


def test_stride_keeps_only_every_kth_sample(library, connections):
    strided = find_connections(library, WEIGHTS, ConnectionSettings(stride=3))
    assert np.all(strided.from_sample % 3 == 0) and np.all(strided.to_sample % 3 == 0)
    full = as_dict(connections)
    assert as_dict(strided) == {k: t for k, t in full.items() if k[1] % 3 == 0 and k[3] % 3 == 0}


def test_psi_is_a_symmetry_by_default_and_enters_when_literal():
    base = np.tile(make_trims(1)[0].x9, (3, 1))
    # Same state, headings 1 rad apart: a splice symmetry, but t_ab = w_psi * 1 rad when literal.
    lib = hand_library([base, base], [np.zeros(3), np.full(3, 1.0)])
    symmetric = find_connections(lib, WEIGHTS)
    assert len(symmetric) == 2 * 9 and np.all(symmetric.t_ab == 0)
    assert WEIGHTS.w[PSI] * 1.0 > 2.5
    assert len(find_connections(lib, WEIGHTS, ConnectionSettings(literal=True))) == 0
    # Headings 0.01 rad apart across 0 and across +-pi: literal t_ab = w_psi * 0.01.
    for first, second in ((0.005, -0.005), (np.pi - 0.005, -np.pi + 0.005)):
        wrap = hand_library([base, base], [np.full(3, first), np.full(3, second)])
        literal = find_connections(wrap, WEIGHTS, ConnectionSettings(literal=True))
        assert len(literal) == 2 * 9
        np.testing.assert_allclose(literal.t_ab, WEIGHTS.w[PSI] * 0.01, rtol=1e-5)
        brute = brute_force_pairs(sample_points(wrap), WEIGHTS, ConnectionSettings(literal=True))
        assert len(brute) == 2 * 9


def test_literal_connections_are_a_subset_of_symmetric_ones(library, connections):
    literal = as_dict(find_connections(library, WEIGHTS, ConnectionSettings(literal=True)))
    full = as_dict(connections)
    assert 0 < len(literal) < len(full)
    assert all(full[k] <= t for k, t in literal.items())


def test_a_spliced_trajectory_has_no_position_or_heading_jump(library, connections):
    c = connections
    mans = library.maneuvers
    # Every connection: b's sample j placed by the stored splice meets a's sample i.
    pos_a = np.array([mans[a].position[i] for a, i in zip(c.from_maneuver, c.from_sample,
                                                           strict=True)])
    head_a = np.array([mans[a].heading[i] for a, i in zip(c.from_maneuver, c.from_sample,
                                                           strict=True)])
    for k in range(len(c)):
        b, j = c.to_maneuver[k], c.to_sample[k]
        world, heading = place(c.translation[k].astype(float), float(c.yaw[k]),
                               mans[b].position[j:j + 1], mans[b].heading[j:j + 1])
        assert np.linalg.norm(world[0] - pos_a[k]) < 1e-4  # float32 storage, < 1 km
        assert abs(np.angle(np.exp(1j * (heading[0] - head_a[k])))) < 1e-6
    # A few whole trajectories: a up to i, then b from j; no step bigger than the largest
    # step inside either maneuver.
    rng = np.random.default_rng(0)
    last = np.array([m.samples - 1 for m in mans])
    inner = np.flatnonzero((c.from_sample > 0) & (c.to_sample < last[c.to_maneuver]))
    for k in rng.choice(inner, 20, replace=False):
        a, i, b, j = c.from_maneuver[k], c.from_sample[k], c.to_maneuver[k], c.to_sample[k]
        tail, tail_heading = place(c.translation[k].astype(float), float(c.yaw[k]),
                                   mans[b].position[j:], mans[b].heading[j:])
        path = np.concatenate([mans[a].position[:i + 1], tail[1:]])
        heading = np.concatenate([mans[a].heading[:i + 1], tail_heading[1:]])
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        largest = max(np.linalg.norm(np.diff(m.position, axis=0), axis=1).max()
                      for m in (mans[a], mans[b]))
        assert steps.max() <= largest + 1e-4
        turns = np.abs(np.angle(np.exp(1j * np.diff(heading))))
        largest_turn = max(np.abs(np.diff(m.heading)).max() for m in (mans[a], mans[b]))
        assert turns.max() <= largest_turn + 1e-6


def test_splices_on_the_default_fdm_library_are_continuous():
    from mi_planner.library import DEFAULT_LIBRARY, load_library

    if not DEFAULT_LIBRARY.is_file():
        pytest.skip(f'{DEFAULT_LIBRARY} missing')
    lib = load_library(DEFAULT_LIBRARY)
    c = find_connections(lib, WEIGHTS, ConnectionSettings(stride=20, threshold=1.0))
    assert len(c) > 1000
    offsets = np.cumsum([0] + [m.samples for m in lib.maneuvers])
    position = np.concatenate([m.position for m in lib.maneuvers])
    heading = np.concatenate([m.heading for m in lib.maneuvers])
    src, dst = offsets[c.from_maneuver] + c.from_sample, offsets[c.to_maneuver] + c.to_sample
    yaw = c.yaw.astype(float)
    placed = np.empty((len(c), 3))
    placed[:, :2] = c.translation[:, :2] + rotate_z(yaw, position[dst, :2])
    placed[:, 2] = c.translation[:, 2] + position[dst, 2]
    jump = np.linalg.norm(placed - position[src], axis=1)
    assert np.abs(position).max() < 1000 and jump.max() < 1e-3  # float32 of < 1 km
    turn = np.angle(np.exp(1j * (heading[dst] + yaw - heading[src])))
    assert np.abs(turn).max() < 1e-5


finite = st.floats(-500, 500, allow_nan=False)
angle = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(pa=st.lists(st.tuples(finite, finite, finite), min_size=2, max_size=5),
       pb=st.lists(st.tuples(finite, finite, finite), min_size=2, max_size=5),
       ha=st.lists(angle, min_size=5, max_size=5), hb=st.lists(angle, min_size=5, max_size=5),
       i=st.integers(0, 4), j=st.integers(0, 4))
def test_splice_transform_properties(pa, pb, ha, hb, i, j):
    i, j = i % len(pa), j % len(pb)
    pos = [np.array(pa, float), np.array(pb, float)]
    head = [np.array(ha[:len(pa)]), np.array(hb[:len(pb)])]
    lib = Library(trims=make_trims(1), maneuvers=tuple(
        Maneuver(id=k, name=f'm{k}', kind=KIND_MANEUVER, start_trim=0, end_trim=0,
                 time=np.arange(len(p)) * 0.1, position=p, heading=h,
                 state=np.zeros((len(p), 9)), controls=np.zeros((len(p), 4)))
        for k, (p, h) in enumerate(zip(pos, head, strict=True))), sample_period=0.1,
        fdm_hash='h', generator_version='t')
    translation, yaw = splice(lib, 0, i, 1, j)
    world, heading = place(translation, yaw, pos[1], head[1])
    np.testing.assert_allclose(world[j], pos[0][i], atol=1e-9)  # b[j] meets a[i]
    assert heading[j] == pytest.approx(head[0][i], abs=1e-9)
    # rigid: distances within b and heading differences are preserved
    np.testing.assert_allclose(np.linalg.norm(world - world[j], axis=1),
                               np.linalg.norm(pos[1] - pos[1][j], axis=1), atol=1e-9)
    np.testing.assert_allclose(heading - heading[j], head[1] - head[1][j], atol=1e-9)
    # the vectorised splice agrees, with yaw wrapped to (-pi, pi]
    many_t, many_yaw = splice_many(lib, np.array([0]), np.array([i]), np.array([1]),
                                   np.array([j]))
    np.testing.assert_allclose(many_t[0], translation, atol=1e-9)
    assert -np.pi < many_yaw[0] <= np.pi
    assert np.cos(many_yaw[0] - yaw) == pytest.approx(1.0)


def test_file_round_trip_and_pruned_subset(tmp_path, library, connections):
    path = tmp_path / 'c.npz'
    save_connections(path, connections)
    loaded = load_connections(path, library_id=library.library_id)
    for name in ('from_maneuver', 'from_sample', 'to_maneuver', 'to_sample', 't_ab',
                 'translation', 'yaw', 'utility'):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(connections, name))
        assert getattr(loaded, name).dtype == getattr(connections, name).dtype
    assert loaded.settings == connections.settings
    assert loaded.weights == WEIGHTS
    assert loaded.library_id == library.library_id and loaded.full_count is None
    assert connections.nbytes == 40 * len(connections)

    useful = connections.with_utility(np.arange(len(connections)) % 7)
    pruned = useful.subset(useful.utility >= 5)
    assert len(pruned) == np.count_nonzero(np.arange(len(connections)) % 7 >= 5)
    assert pruned.full_count == len(connections)
    save_connections(tmp_path / 'p.npz', pruned)
    again = load_connections(tmp_path / 'p.npz', library_id=library.library_id)
    assert again.full_count == len(connections) and len(again) == len(pruned)
    np.testing.assert_array_equal(again.utility, pruned.utility)
    np.testing.assert_array_equal(again.leaving(3), pruned.leaving(3))
    assert again.subset([0, 1]).full_count == len(connections)
    with pytest.raises(LibraryError, match='out of range'):
        connections.subset([len(connections)])


def rewrite(path, connections, **changes):
    """Write `connections` with metadata entries changed (format and version are keywords)."""
    names = ('from_maneuver', 'from_sample', 'to_maneuver', 'to_sample', 't_ab',
             'translation', 'yaw', 'utility')
    arrays = {n: getattr(connections, n) for n in names}
    arrays.update(changes.pop('arrays', {}))
    meta = {'library_id': connections.library_id,
            'settings': {'threshold': 2.5, 'stride': 1, 'literal': False},
            'weights': WEIGHTS.to_meta(), 'counts': {'connections': len(connections),
                                                     'full_count': None}}
    meta.update(changes.pop('meta', {}))
    write_npz(path, changes.pop('format', 'mi-connection-library'),
              changes.pop('version', 1), arrays, meta, overwrite=True)


def test_bad_files_are_refused_naming_the_problem(tmp_path, library, connections):
    good = tmp_path / 'good.npz'
    save_connections(good, connections)
    blob = good.read_bytes()
    cases = {}

    def case(name, match):
        cases[tmp_path / f'{name}.npz'] = match
        return tmp_path / f'{name}.npz'

    case('truncated', 'truncated or corrupt').write_bytes(blob[:len(blob) // 2])
    case('garbage', 'truncated or corrupt').write_bytes(b'not a zip file at all' * 10)
    rewrite(case('version', 'format version 2, this software reads version 1'), connections,
            version=2)
    rewrite(case('format', "not a connection library \\(format 'mi-primitive-library'"),
            connections, format='mi-primitive-library')
    rewrite(case('count', 'metadata says'), connections,
            meta={'counts': {'connections': 3, 'full_count': None}})
    rewrite(case('dtype', "'t_ab' has dtype float64"), connections,
            arrays={'t_ab': connections.t_ab.astype(np.float64)})
    rewrite(case('shape', "'yaw' has shape"), connections, arrays={'yaw': connections.yaw[:-1]})
    rewrite(case('unsorted', 'not sorted'), connections,
            arrays={'from_sample': connections.from_sample[::-1].copy()})
    rewrite(case('no_settings', 'inconsistent connection library metadata'), connections,
            meta={'settings': {}})
    # an array changed after the digests were written
    tampered = case('tampered', "array 'yaw' is corrupt \\(checksum mismatch\\)")
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(tampered, 'w') as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == 'yaw.npy':
                data = data[:-4] + b'\x00\x00\x80\x3f'
            dst.writestr(item, data)
    for path, match in cases.items():
        with pytest.raises(LibraryError, match=match):
            load_connections(path)
    with pytest.raises(LibraryError, match='no such connection library file'):
        load_connections(tmp_path / 'missing.npz')
    with pytest.raises(LibraryError, match='built for primitive library .* not 0123'):
        load_connections(good, library_id='0123456789abcdef')
    primitive = tmp_path / 'library.npz'
    save_library(primitive, library)
    with pytest.raises(LibraryError, match='not a connection library'):
        load_connections(primitive)
    meta = json.loads(np.load(good)['meta'].tobytes())
    assert meta['weights']['w'] == pytest.approx(WEIGHTS.w.tolist())


def test_commands_build_and_info(tmp_path, library, connections, capsys):
    lib_path, first, second = tmp_path / 'lib.npz', tmp_path / 'c1.npz', tmp_path / 'c2.npz'
    save_library(lib_path, library)
    save_connections(first, connections)  # carries the stand-in weights
    assert cli.main(['connections', 'build', str(lib_path), '--out', str(second),
                     '--weights-from', str(first), '--threshold', '2.0', '--stride', '2']) == 0
    assert 'connections among 14 maneuvers' in capsys.readouterr().out
    built = load_connections(second, library_id=library.library_id)
    assert built.settings == ConnectionSettings(threshold=2.0, stride=2)
    assert as_dict(built) == {k: t for k, t in as_dict(connections).items()
                              if t < 2.0 and k[1] % 2 == 0 and k[3] % 2 == 0}
    assert cli.main(['connections', 'build', str(lib_path), '--out', str(second),
                     '--weights-from', str(first)]) == 2
    assert 'exists' in capsys.readouterr().err
    assert cli.main(['connections', 'count', str(lib_path), '--weights-from', str(first),
                     '--thresholds', '1.0', '2.5']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1].split()[:3] == ['2.500', 's', str(len(connections))]
    assert lines[-2].split()[:3] == ['1.000', 's', str(np.count_nonzero(connections.t_ab < 1))]
    assert cli.main(['connections', 'info', str(second), '--library', str(lib_path)]) == 0
    out = capsys.readouterr().out
    assert f'{len(built)} connections' in out and 'matches --library' in out
    assert 'stride 2' in out and 'weights from stand-in' in out


def test_connection_order_is_the_same_for_any_order_of_the_pairs(library):
    """Rows sorted by (source, t_ab, target): no ties, so no sort or pair order changes them."""
    points = sample_points(library, 1)
    pairs = indexed_pairs(points, WEIGHTS, ConnectionSettings())

    def build(order):
        return from_pairs(library.library_id, library, points.maneuver[pairs.source[order]],
                          points.sample[pairs.source[order]], points.maneuver[pairs.target[order]],
                          points.sample[pairs.target[order]], pairs.t_ab[order],
                          ConnectionSettings(), WEIGHTS)

    a = build(np.arange(len(pairs)))
    b = build(np.random.default_rng(3).permutation(len(pairs)))
    for name in ('from_maneuver', 'from_sample', 'to_maneuver', 'to_sample', 't_ab',
                 'translation', 'yaw'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    key = np.stack([a.from_maneuver, a.from_sample, a.t_ab.view(np.int32), a.to_maneuver,
                    a.to_sample])
    assert (np.diff(np.lexsort(key[::-1])) == 1).all()  # already in lexicographic order
