"""The Fig. 6 (right) experiment: pass rate of pruned connection libraries (paper Sec. IV.C).

Every library variant flies the same evaluation fields (`field_from_seed(s)` for s in
first_seed .. first_seed + fields - 1, 750 m, paper-like) with perfect tracking and the
deterministic planner of a flight profile (mi_planner.profile, default `montecarlo`: the
Monte Carlo's own); a field passes when it is crossed
without a collision. Variants: the full library, no connections (the baseline Maneuver
Automaton), and at each of `sizes` library fractions (log-spaced from fraction_min to
fraction_max, the paper's 0.83 % to 14 %) the Monte-Carlo-pruned library (`prune_top` of the
tally) and a randomly pruned one of the same size (`prune_random`, generator seeded with
random_seed at every size).

Runs on a Dask client: a task is one variant on `fields_per_task` fields; workers build each
pruned variant once (a worker-side cache) from the full library and the tally file.
"""

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_lab.montecarlo import (
    LibraryFiles,
    MonteCarloError,
    fly_counted,
    load_tally,
    prune_random,
    prune_top,
    tally_for,
    worker_libraries,
    worker_planner,
)
from mi_planner.connections import ConnectionLibrary
from mi_planner.profile import MONTECARLO, FlightProfile
from mi_sensor.field import field_from_seed

FULL = 'full'
NONE = 'none'
MONTE_CARLO = 'mc'
RANDOM = 'random'


@dataclass(frozen=True)
class PruningExperimentSettings:
    """Fields, evaluation seeds, library sizes and the planner of the experiment."""

    fields: int = 100
    first_seed: int = 200_000   # evaluation seeds: disjoint from development and Monte Carlo
    sizes: int = 30
    fraction_min: float = 0.0083
    fraction_max: float = 0.14
    random_seed: int = 1
    fields_per_task: int = 10
    profile: FlightProfile = MONTECARLO

    def __post_init__(self) -> None:
        if min(self.fields, self.sizes, self.fields_per_task) < 1:
            raise MonteCarloError('fields, sizes and fields_per_task must be >= 1')
        if not 0 < self.fraction_min <= self.fraction_max <= 1:
            raise MonteCarloError('need 0 < fraction_min <= fraction_max <= 1')

    def fractions(self) -> np.ndarray:
        """The library fractions, log-spaced (one value when sizes is 1: fraction_min)."""
        return np.geomspace(self.fraction_min, self.fraction_max, self.sizes)

    def seeds(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.fields))


@dataclass(frozen=True)
class Variant:
    """A connection library to evaluate: kind FULL, NONE, MONTE_CARLO or RANDOM, its fraction
    of the full library and the random pruning seed."""

    kind: str
    fraction: float = 1.0
    seed: int = 0


@dataclass(frozen=True)
class FlightRecord:
    """One evaluation flight: field seed, passed, why it ended, x reached [m], interruptions."""

    seed: int
    passed: bool
    reason: str
    distance: float
    interruptions: int


def variants(settings: PruningExperimentSettings) -> list[Variant]:
    """Full, none, then Monte Carlo and random at every fraction."""
    out = [Variant(FULL), Variant(NONE)]
    for fraction in settings.fractions():
        out += [Variant(MONTE_CARLO, float(fraction)),
                Variant(RANDOM, float(fraction), settings.random_seed)]
    return out


@functools.lru_cache(maxsize=1)
def _worker_tally(path: str):
    return load_tally(Path(path))


@functools.lru_cache(maxsize=6)
def variant_connections(files: LibraryFiles, tally_path: str | None,
                        variant: Variant) -> ConnectionLibrary | None:
    """The connection library of `variant` (None: no connections), built once per process."""
    _, full = worker_libraries(files)
    if variant.kind == FULL:
        return full
    if variant.kind == NONE:
        return None
    if variant.kind == RANDOM:
        return prune_random(full, variant.fraction, np.random.default_rng(variant.seed))
    if variant.kind == MONTE_CARLO:
        if tally_path is None:
            raise MonteCarloError('Monte-Carlo-pruned variants need a tally file')
        return prune_top(full, tally_for(_worker_tally(tally_path), full), variant.fraction)
    raise MonteCarloError(f'unknown variant kind {variant.kind!r}')


def evaluate_task(files: LibraryFiles, tally_path: str | None, variant: Variant,
                  seeds: list[int], profile: FlightProfile) -> list[FlightRecord]:
    """Fly `variant` on the fields of `seeds` (a Dask task)."""
    library, _ = worker_libraries(files)
    connections = variant_connections(files, tally_path, variant)
    search = worker_planner(files, profile.search)
    records = []
    for seed in seeds:
        outcome = fly_counted(field_from_seed(seed, profile.field), library, connections,
                              profile, search)
        records.append(FlightRecord(seed, outcome.success, outcome.reason, outcome.distance,
                                    outcome.interruptions))
    return records


def run_experiment(client, files: LibraryFiles, tally_path: Path | None,
                   settings: PruningExperimentSettings,
                   progress: Callable[[int], None] | None = None
                   ) -> dict[Variant, list[FlightRecord]]:
    """Every variant on every evaluation field; records per variant in seed order.
    `progress(flights)` is called as tasks finish."""
    from distributed import as_completed

    tally = None if tally_path is None else str(tally_path)
    blocks = list(chunked(settings.seeds(), settings.fields_per_task))
    # variant-major order: a worker mostly builds each pruned variant once
    jobs = [(v, b) for v in variants(settings) for b in blocks]
    futures = [client.submit(evaluate_task, files, tally, v, b, settings.profile, pure=False)
               for v, b in jobs]
    owner = {f.key: v for f, (v, _) in zip(futures, jobs, strict=True)}
    results: dict[Variant, list[FlightRecord]] = {v: [] for v in variants(settings)}
    try:
        for future in as_completed(futures):
            records = future.result()
            results[owner[future.key]] += records
            if progress is not None:
                progress(len(records))
    finally:
        client.cancel(futures)
    return {v: sorted(r, key=lambda rec: rec.seed) for v, r in results.items()}


def chunked(items: list, size: int) -> Iterable[list]:
    """`items` in consecutive lists of at most `size`."""
    for start in range(0, len(items), size):
        yield items[start:start + size]


def pass_rate(records: list[FlightRecord]) -> float:
    """Fraction of the flights that passed."""
    return float(np.mean([r.passed for r in records])) if records else float('nan')
