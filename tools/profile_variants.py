"""Flight-profile variants on the development seeds: the evidence behind a profile's settings
(docs/results/robustness/development/agile.md, controller.md). Not a result: development
seeds 0-99 only.

Each `--variant NAME:part.field=value[,...]` replaces fields of the base profile (`--profile`,
default the library's: `mi_planner.profile.profile_for`), part `search` (Hybrid A*'s
SearchSettings) or `replanner` (Algorithm 1's ReplannerSettings), or of the primitive tracker's
`--controller` tuning (default the matrix's), part `controller` (ControllerSettings; FDM flights
only); the base itself is the variant `base`. Per variant one line: passed fields, Wilson 95 %
interval, interruptions, failed decisions (kinematic) or mean / largest FDM-to-plan error (FDM),
and the failures by reason.

- `--kinematic`: perfect tracking (`mi_lab.harness.fly`), re-plans from the reference (a
  kinematic flight has no flown state), still air; a field costs well under a CPU second.
- otherwise one matrix cell (`--air`, `--planner`) with the FDM in the loop
  (`mi_lab.matrix.run_cells`, Dask workers, cached in `--cache`, keyed as the matrix keys).

    .venv/bin/python tools/profile_variants.py --library agile --kinematic \\
        --variant w6:search.heuristic_weight=6 --variant s80:search.time_budget=0.08
    .venv/bin/python tools/profile_variants.py --library agile --air moderate \\
        --variant w6:search.heuristic_weight=6 --variant at5:controller.along_track_gain=0.5
"""

import argparse
import ast
import collections
import dataclasses
import sys
import time
from pathlib import Path

from mi_controller.controller import CONTROLLER_TUNINGS, ControllerSettings
from mi_lab.matrix import (
    AIRS,
    PLANNERS,
    Cell,
    MatrixSettings,
    local_client,
    run_cells,
    summarize_cell,
    wilson,
)
from mi_planner.profile import FlightProfile, profile_for, profile_named

DEVELOPMENT_FIELDS = 100  # seeds 0-99


@dataclasses.dataclass(frozen=True)
class Variant:
    """A base profile and controller with some of their fields replaced."""

    profile: FlightProfile
    controller: ControllerSettings


def variant(base: FlightProfile, controller: ControllerSettings, spec: str) -> Variant:
    """`NAME:part.field=value,...` applied to `base` and `controller` (module docstring)."""
    name, _, changes = spec.partition(':')
    parts = {'search': base.search, 'replanner': base.replanner, 'controller': controller}
    for change in filter(None, changes.split(',')):
        key, _, text = change.partition('=')
        part, _, field = key.strip().partition('.')
        if part not in parts or field not in {f.name for f in dataclasses.fields(parts[part])}:
            raise SystemExit(f'variant {name!r}: {key!r} is not search.<field> or '
                             f'replanner.<field> of the profile or controller.<field>')
        try:
            value = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            raise SystemExit(f'variant {name!r}: {text!r} is not a Python literal (quote a '
                             f"string: part.field='text')") from None
        parts[part] = dataclasses.replace(parts[part], **{field: value})
    controller = parts.pop('controller')
    return Variant(dataclasses.replace(base, name=f'{base.name}+{name}', **parts), controller)


def kinematic_line(library_name: str, profile: FlightProfile, fields: int) -> str:
    from mi_lab.montecarlo import fly_counted, library_files, worker_libraries
    from mi_planner.interruption import REPLAN_FROM_REFERENCE
    from mi_planner.library import resolve_connections, resolve_library
    from mi_sensor.field import field_from_seed

    library, connections = worker_libraries(library_files(resolve_library(library_name),
                                                          resolve_connections(library_name)))
    # fly_counted flies interruption exactly when it is given connections
    connections = connections if profile.replanner.interruption else None
    profile = dataclasses.replace(profile, replanner=dataclasses.replace(
        profile.replanner, replan_from=REPLAN_FROM_REFERENCE))
    wins, interruptions, failed, reasons = 0, 0, 0, collections.Counter()
    for seed in range(fields):
        o = fly_counted(field_from_seed(seed, profile.field), library, connections, profile)
        wins += o.success
        interruptions += o.interruptions
        failed += o.failures
        if not o.success:
            reasons[o.reason.split(':')[0]] += 1
    low, high = wilson(wins, fields)
    return (f'{profile.name}: kinematic {wins}/{fields} [{100 * low:.0f}, {100 * high:.0f}] %, '
            f'{interruptions} interruptions, {failed} failed decisions, {dict(reasons)}')


def fdm_line(client, cell: Cell, variant: Variant, fields: int, cache: Path) -> str:
    profile = variant.profile
    settings = MatrixSettings(fields=fields, seed_base=0, profile=profile,
                              controller=variant.controller)
    rows = run_cells(client, [cell], settings, cache)[0][cell]
    s = summarize_cell(cell, rows)
    reasons = collections.Counter(r.reason.split(':')[0] for r in rows if not r.success)
    return (f'{profile.name}: {cell.key} {sum(r.success for r in rows)}/{fields} '
            f'[{100 * s.success_low:.0f}, {100 * s.success_high:.0f}] %, error '
            f'{s.mean_error_m:.2f} / {s.max_error_m:.1f} m, {s.mean_interruptions:.2f} '
            f'interruptions per flight, {dict(reasons)}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--library', default='gentle', help='gentle or agile')
    parser.add_argument('--profile', default='', help='base profile (default the library\'s)')
    parser.add_argument('--variant', action='append', default=[], metavar='NAME:CHANGES')
    parser.add_argument('--controller', choices=tuple(CONTROLLER_TUNINGS),
                        default='moving-air', help='base controller tuning (the matrix\'s)')
    parser.add_argument('--kinematic', action='store_true')
    parser.add_argument('--air', choices=AIRS, default='moderate')
    parser.add_argument('--planner', choices=PLANNERS, default='mi_extended')
    parser.add_argument('--fields', type=int, default=DEVELOPMENT_FIELDS,
                        help='seeds 0 .. fields - 1 (at most 100: development seeds only)')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--cache', type=Path, default=Path('/tmp/mi-profile-variants'))
    args = parser.parse_args()
    if not 1 <= args.fields <= DEVELOPMENT_FIELDS:
        parser.error(f'--fields must be 1-{DEVELOPMENT_FIELDS}: development seeds only')
    base = profile_named(args.profile) if args.profile else profile_for(args.library)
    controller = CONTROLLER_TUNINGS[args.controller]
    variants = [variant(base, controller, spec) for spec in ['base', *args.variant]]
    start = time.time()
    if args.kinematic:
        if any(v.controller != controller for v in variants):
            parser.error('controller.<field> variants need the FDM (kinematic flights have no '
                         'controller)')
        for v in variants:
            print(kinematic_line(args.library, v.profile, args.fields), flush=True)
    else:
        cell = Cell(args.library, args.air, args.planner)
        with local_client(args.workers) as client:
            for v in variants:
                print(fdm_line(client, cell, v, args.fields, args.cache), flush=True)
    print(f'{len(variants)} profiles x {args.fields} fields in {time.time() - start:.0f} s wall')
    return 0


if __name__ == '__main__':
    sys.exit(main())
