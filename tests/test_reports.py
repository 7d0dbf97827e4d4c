"""The reports of the lab's commands, from fixed small results to their exact text
(mi_lab.pruning_experiment, mi_lab.montecarlo.describe_tally, mi_lab.experiment_report,
mi_lab.library_report, mi_lab.connection_report)."""

import math

import numpy as np
import pytest

from mi_lab.connection_report import weights_lines
from mi_lab.experiment_report import fields_csv, fields_summary, fighter_markdown
from mi_lab.experiments import FieldFlightSettings, FieldResult, summarize
from mi_lab.library_builder import ManeuverReport
from mi_lab.library_report import report_csv
from mi_lab.montecarlo import ChunkTally, MonteCarloError, Tally, describe_tally
from mi_lab.pruning_experiment import (
    FlightRecord,
    PruningExperimentSettings,
    Variant,
    flights_csv,
    knee,
    library_summary,
    pass_rates_csv,
    rate_rows,
    summary_markdown,
    target_status,
    variants,
)
from mi_planner.weights import ConnectionWeights


def tally(chunks_total=2):
    chunk = ChunkTally(chunk=0, rows=np.array([1, 3]), counts=np.array([2, 1]), interrupted=3,
                       from_trim=2, failed=1, flights=4, crossed=3)
    return Tally(fingerprint='f' * 16, seed=7, settings={'decisions': 12, 'chunk_decisions': 6},
                 library_id='lib0', connections_id='conn0', connection_count=5,
                 chunks_total=chunks_total, chunks={0: chunk})


def record(seed, passed, distance, interruptions):
    return FlightRecord(seed, passed, 'goal' if passed else 'collision', distance,
                        interruptions)


SETTINGS = PruningExperimentSettings(fields=2, first_seed=100, sizes=1, connections_min=4,
                                     fraction_max=0.01, random_seeds=(3,))
RESULTS = {Variant('full'): [record(100, True, 750.0, 2), record(101, True, 750.0, 1)],
           Variant('none'): [record(100, False, 312.25, 0), record(101, True, 750.0, 0)],
           Variant('mc', 4): [record(100, True, 750.0, 1), record(101, False, 401.0, 1)],
           Variant('random', 4, 3): [record(100, False, 200.0, 0),
                                        record(101, False, 99.94, 0)]}


def test_pass_rate_rows_and_csvs():
    rows = rate_rows(RESULTS, 400)
    assert [(r['library'], r['connections'], r['passed'], r['pass_rate']) for r in rows] == [
        ('full', 400, 2, 1.0), ('none', 0, 1, 0.5), ('mc', 4, 1, 0.5), ('random', 4, 0, 0.0)]
    assert pass_rates_csv(rows) == (
        'library,random_seed,percent,connections,passed,fields,pass_rate,pass_low,pass_high,'
        'mean_distance\n'
        'full,0,100,400,2,2,1,0.34238,1,750\n'          # Wilson of 2/2: 0.342 by hand
        'none,0,0,0,1,2,0.5,0.0945312,0.905469,531.125\n'
        'mc,0,1,4,1,2,0.5,0.0945312,0.905469,575.5\n'
        'random,3,1,4,0,2,0,0,0.65762,149.97\n')
    assert flights_csv(RESULTS, rows) == (
        'library,random_seed,percent,field_seed,passed,reason,distance_m,interruptions\n'
        'full,0,100,100,1,goal,750.0,2\n'
        'full,0,100,101,1,goal,750.0,1\n'
        'none,0,0,100,0,collision,312.2,0\n'
        'none,0,0,101,1,goal,750.0,0\n'
        'mc,0,1,100,1,goal,750.0,1\n'
        'mc,0,1,101,0,collision,401.0,1\n'
        'random,3,1,100,0,collision,200.0,0\n'
        'random,3,1,101,0,collision,99.9,0\n')


def test_pruning_summary_json_entry():
    rows = rate_rows(RESULTS, 400)
    entry = library_summary(rows, SETTINGS, tally(), {'wall_time_s': 12.3})
    assert {k: entry[k] for k in ('full_pass', 'none_pass', 'connections_total',
                                  'connections_used', 'mc_pruned_knee_percent',
                                  'mc_pruned_knee_connections', 'random_knee_percent',
                                  'mc_pruned_dropoff_seen', 'wall_time_s')} == {
        'full_pass': 100.0, 'none_pass': 50.0, 'connections_total': 400,
        'connections_used': 2, 'mc_pruned_knee_percent': None,
        'mc_pruned_knee_connections': None, 'random_knee_percent': None,
        'mc_pruned_dropoff_seen': True, 'wall_time_s': 12.3}
    assert [(s['connections'], s['mc_pruned_pass'], s['random_pass']) for s in entry['sizes']] \
        == [(4, 50.0, 0.0)]
    # the knee: the smallest size within 3 points of the full library
    sizes = [{'connections': n, 'percent': n / 4, 'p': p}
             for n, p in ((10, 60.0), (20, 77.0), (40, 81.0))]
    assert knee(sizes, 'p', 80.0)['connections'] == 20 and knee(sizes, 'p', 85.0) is None


def test_pruning_sizes_run_from_100_connections_to_14_percent():
    settings = PruningExperimentSettings()
    sizes = settings.sizes_of(2_239_308)
    assert len(sizes) == 30 and sizes[0] == 100 and sizes[-1] == round(0.14 * 2_239_308)
    ratios = np.diff(np.log(sizes))
    np.testing.assert_allclose(ratios, ratios.mean(), atol=0.01)  # log-spaced (rounded)
    kinds = variants(settings, 2_239_308)
    assert len(kinds) == 2 + 30 * 4 and kinds[:2] == [Variant('full'), Variant('none')]
    assert {v.seed for v in kinds if v.kind == 'random'} == {1, 2, 3}
    assert settings.fields == 200 and settings.seeds()[-1] == 200_199
    with pytest.raises(MonteCarloError, match='connections_min'):
        settings.sizes_of(500)  # 14 % of 500 is below 100


def test_target_status_picks_the_best_small_mc_row():
    rows = rate_rows(RESULTS, 400)
    best, gap, verdict = target_status(rows)
    assert best is rows[2] and gap == 50.0 and verdict == 'MISSED by 47.0 points'
    assert target_status([r for r in rows if r['library'] != 'mc'])[0] is None


def test_pruning_summary_says_when_no_connections_pass_as_much_as_all():
    results = dict(RESULTS)
    results[Variant('none')] = RESULTS[Variant('full')]
    trivial = summary_markdown(rate_rows(results, 400), SETTINGS, tally(), 1.0, 2, 'mi')
    assert 'met trivially (no drop-off can be shown)' in trivial
    assert 'met trivially' not in summary_markdown(rate_rows(RESULTS, 400), SETTINGS,
                                                   tally(), 1.0, 2, 'mi')


def test_pruning_summary_text():
    text = summary_markdown(rate_rows(RESULTS, 400), SETTINGS, tally(), 12.3, 2,
                            'mi montecarlo experiment --fields 2')
    assert text == '\n'.join([
        '# Fig. 6: pass rate of pruned connection libraries',
        '',
        'Command: `mi montecarlo experiment --fields 2`',
        '',
        '- Evaluation: 2 paper-like 750 m fields, `field_from_seed(s)` for s in 100..101; '
        'perfect tracking, 100 m sensor, bumper 10 m; a field passes when crossed without '
        'collision. Intervals: Wilson 95 %.',
        '- Library sizes: 1 sizes log-spaced from 4 connections (1 %) to 4 (1 %) of the full '
        'library (400 connections); random pruning: the mean of seeds 3 (its interval over '
        'their flights together).',
        '- Monte Carlo tally: 6 re-planning decisions from seed 7 (3 interrupted, 2 from trims, '
        '1 failed; 4 fields), 2 connections with utility > 0. Ties in utility go to the smaller '
        't_ab.',
        '- Planner: profile `montecarlo` (Hybrid A* heuristic weight 2), deterministic '
        'counting clock (30 us per call) in place of the wall-time budgets, so every number '
        'here is reproducible.',
        '- 8 flights in 12 s on 2 Dask workers.',
        '',
        'Full library: 100.0 % [34.2, 100.0]; no connections: 50.0 %.',
        '',
        'Smallest size within 3 points of the full library: MC-pruned no tested size, random '
        'no tested size. MC-pruned drop-off (a size >= 10 points below the full library): seen.',
        '',
        '## Target: MC-pruned library at <= 1.5 % within 3 points of the full library',
        '',
        '**MISSED by 47.0 points**: best MC-pruned size at or below 1.5 % is 1.00 % '
        '(4 connections) at 50.0 %, +50.0 points below the full library (negative: above it).',
        '',
        '## Pass rates',
        '',
        '| size [%] | connections | MC-pruned [%] | 95 % | random, mean [%] | 95 % |',
        '| ---: | ---: | ---: | ---: | ---: | ---: |',
        '| 1 | 4 | 50.0 | 9-91 | 0.0 | 0-66 |',
        '',
        '![pass rate](pass_rate.png)',
        '',
        "Fig. 6, left: a Monte Carlo flight (the first of the tally's chunk 0 that interrupted "
        'a maneuver): obstacles enter the 100 m horizon and force the re-planning decisions the '
        'tally counts.',
        '',
        '![a Monte Carlo flight](montecarlo_flight.png)',
        ''])


def test_tally_description_of_a_checkpoint_and_a_complete_tally():
    assert describe_tally(tally(), 'T.npz') == [
        'T.npz: seed 7, 1 of 2 chunks (checkpoint), 6 of 12 decisions (3 interrupted, 2 from '
        'trims, 1 failed) on 4 fields',
        '  connections conn0 (5 rows), 2 used',
        '  chunks 0..0 are done: `mi montecarlo run --decisions 6 --seed 7 --checkpoint T.npz '
        '...` makes the complete tally of that many decisions now']
    assert describe_tally(tally(chunks_total=1), 'T.npz')[0].startswith(
        'T.npz: seed 7, 1 of 1 chunks (complete),')
    assert len(describe_tally(tally(chunks_total=1), 'T.npz')) == 2


def test_library_build_report_csv():
    reports = [ManeuverReport('turn_left', True, 'ok', 3.456, 0.1234, 0.5),
               ManeuverReport('snap', False, 'no end trim', math.nan, math.nan, math.nan)]
    assert report_csv(reports) == (
        'name,kept,reason,duration_s,refly_mean_m,refly_max_m\r\n'
        'turn_left,1,ok,3.46,0.123,0.500\r\n'
        'snap,0,no end trim,nan,nan,nan\r\n')


def test_weights_table_in_degrees():
    weights = ConnectionWeights(x0=(math.radians(2.0),) * 5 + (1.0,) + (math.radians(10.0),) * 3,
                                settling_time=(1.0,) * 9, source='test', criterion='by hand')
    lines = weights_lines(weights)
    assert lines[:2] == ['  weights from test: by hand',
                         '   state            x0  t_x0 [s]                w']
    assert lines[2] == '   alpha    2.00 deg        1.00     0.5000 s/deg'
    assert lines[7] == '       u    1.00 m/s        1.00   1.0000 s/(m/s)'
    assert lines[8] == '       p   10.00 deg/s      1.00 0.1000 s/(deg/s)'


def field_result(seed, interruption, success, distance, error, fdm_failure=False):
    return FieldResult(seed=seed, interruption=interruption, success=success,
                       reason='goal' if success else 'collision', distance=distance,
                       path_length=distance + 0.5, flight_time=distance / 22.0,
                       interruptions=int(interruption), replans=2, failed_decisions=0,
                       mean_position_error=error, max_position_error=2 * error,
                       fdm_failure=fdm_failure)


FIELD_RESULTS = [field_result(10000, True, True, 750.0, 1.25),
                 field_result(10000, False, False, 300.0, 0.5),
                 field_result(10001, True, False, 410.0, 5.5, fdm_failure=True),
                 field_result(10001, False, False, 120.0, 0.25)]


def test_fields_csv():
    assert fields_csv(FIELD_RESULTS) == (
        'seed,interruption,success,reason,distance,path_length,flight_time,interruptions,'
        'replans,failed_decisions,mean_position_error,max_position_error,fdm_failure\r\n'
        '10000,True,True,goal,750.000,750.500,34.091,1,2,0,1.250,2.500,False\r\n'
        '10000,False,False,collision,300.000,300.500,13.636,0,2,0,0.500,1.000,False\r\n'
        '10001,True,False,collision,410.000,410.500,18.636,1,2,0,5.500,11.000,True\r\n'
        '10001,False,False,collision,120.000,120.500,5.455,0,2,0,0.250,0.500,False\r\n')


def test_fields_summary_text():
    summaries = (summarize(FIELD_RESULTS, True), summarize(FIELD_RESULTS, False))
    text = fields_summary(summaries, range(10000, 10002), 90.0, FieldFlightSettings(),
                          'mi experiment fields --fields 2')
    assert text == '\n'.join([
        '# Sec. IV.D: random fields, the FDM and the controller in the loop',
        '',
        '2 paper-like fields (750 m, 3 circles r 30-100 m, 4 walls 60-200 m, 400 m corridor, '
        '100 m sensor), seeds 10000-10001 (disjoint from the development seeds 0-99). Drift FDM '
        '(RK4, 100 Hz) under the primitive tracker (default controller settings); Algorithm 1 '
        "with t_h 1 s, bumper 10 m, 400 connections per decision, priority 'earliest', 80 ms "
        'per decision, re-plans from the flown state (also 10 m off the plan); Hybrid A* '
        'defaults (3000 expansions, 50 ms); the budgets run on a '
        'counting clock of 50 us per call, so the numbers reproduce exactly. Command: '
        '`mi experiment fields --fields 2` (1.5 min wall).',
        '',
        '| | ours, with interruption | paper, with | ours, without | paper, without |',
        '| --- | --- | --- | --- | --- |',
        '| success rate | 50.0 % | 53.8 % | 0.0 % | 15.6 % |',
        '| mean distance flown (all flights) | 580 m | 588 m | 210 m | 362 m |',
        '| mean distance before a collision (failed flights) | 410 m | | 210 m | |',
        '| mean position error FDM vs plan | 3.38 m | 9.6 m | 0.38 m | 4.1 m |',
        '| largest position error | 11.0 m | | 1.0 m | |',
        '| interruptions per flight | 1.00 | | 0.00 | |',
        '| FDM failures (ground contact, divergence) | 1 | | 0 | |',
        '',
        'The paper does not say whether its mean distance is over all flights or only the '
        'failed ones; both are given. Distance: the x reached along the field (750 m for a '
        'crossing). Position error: per flight the mean distance between the FDM and the plan '
        'at the same plan time, every 10 ms, then the mean over the flights.',
        '',
        'Target (success >= 80 %, mean position error <= 4 m): **missed**: success 50.0 % is '
        '30.0 points short.',
        ''])
    kinematic = fields_summary(summaries, range(0, 2), 90.0, FieldFlightSettings(fdm=False),
                               'cmd')
    assert kinematic.startswith('# Sec. IV.D: random fields, kinematic loop\n')
    assert '(overlapping the development seeds 0-99). Kinematic loop (perfect tracking), ' \
        'no FDM; Algorithm 1' in kinematic


def test_fighter_table_row():
    rows = [('loop', 'immelmann', 18, 17, 0.789, (0.7111, 1.333), (0.64, 0.98), (1.45, 3.25),
             (0.45, 0.72))]
    lines = fighter_markdown(3, 3492, rows).split('\n')
    assert lines[2].startswith('Eq. 1 connections among the 3 fighter maneuvers (stride 1, '
                               't_ab < 2.5 s, the weights of the product connection library): '
                               '3492. ')
    assert lines[6] == ('| loop -> immelmann | 18 -> 17 | 0.79 s | 0.71 / 1.33 m | '
                        '0.64 / 0.98 m | 1.45 / 3.25 m | 0.45 / 0.72 m |')
    assert lines[-1] == '' and lines[-2].startswith('Plots (Fig. 9 style)')
