"""Random obstacle fields as in the paper (Sec. IV.C-D), and their YAML files.

Conventions (core frame: x north, y east, metres):

- The field runs along +x from the start line x = 0 to the goal line x = `length` (750 m); the
  aircraft has crossed the field when its x reaches `length`.
- The corridor is x in [0, length], y in [-width/2, width/2]; `width` defaults to 400 m (the paper
  does not state one; 400 m leaves about four 45 deg-bank turn diameters at 22 m/s). The planner
  must stay inside it; obstacles may overhang its sides.
- The aircraft starts at the origin, heading north (psi = 0), at `start_altitude` (50 m above the
  ground, NED z = -50 m). Obstacles are unbounded in height, so the altitude never matters for
  collisions.
- Generation: 3 circles with radius uniform in [30, 100] m and 4 walls with length uniform in
  [60, 200] m. A circle's centre and a wall's midpoint are uniform over the corridor, a wall's
  direction uniform in [0, pi). When any part of the obstacle comes closer than `start_clearance`
  (100 m, the sensing range) to the start, its position is redrawn (size and direction kept), so
  the start is free and the sensor sees nothing there. Obstacles may overlap each other, and a
  field is not guaranteed to be passable (the paper's planner fails on some fields too).
  Ids: circles 0, 1, 2, then walls 3 to 6.

File format (YAML, `FORMAT_VERSION` 1): top-level keys `format: mi_obstacle_field`, `version`,
`length`, `width`, `start_altitude`, `seed` (int or null) and `obstacles`, a list of
`{type: circle, id, cx, cy, radius}` or `{type: segment, id, x0, y0, x1, y1}`. Loading rejects
unknown or missing keys, non-numbers, non-finite numbers, radii <= 0, zero-length walls, duplicate
ids and other versions with a `FieldError` naming the file and the key.
"""

import math
import numbers
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from mi_common.fileio import atomic_write
from mi_sensor.errors import FieldError, InvalidObstacleError
from mi_sensor.geometry import Circle, Obstacle, ObstacleSet, Segment

FORMAT_NAME = 'mi_obstacle_field'
FORMAT_VERSION = 1

_TOP_KEYS = ('format', 'version', 'length', 'width', 'start_altitude', 'seed', 'obstacles')
_OBSTACLE_KEYS = {
    'circle': ('type', 'id', 'cx', 'cy', 'radius'),
    'segment': ('type', 'id', 'x0', 'y0', 'x1', 'y1'),
}


@dataclass(frozen=True)
class FieldSettings:
    """How `generate_field` draws a field; lengths [m]. Defaults: the paper's counts and sizes."""

    length: float = 750.0             # [m] start line x = 0 to goal line x = length
    width: float = 400.0              # [m] corridor y in [-width/2, width/2]
    start_altitude: float = 50.0      # [m] above ground at the start
    circle_count: int = 3
    circle_radius_min: float = 30.0   # [m]
    circle_radius_max: float = 100.0  # [m]
    segment_count: int = 4
    segment_length_min: float = 60.0  # [m]
    segment_length_max: float = 200.0 # [m]
    start_clearance: float = 100.0    # [m] least distance from the start to any obstacle
    max_draws: int = 1000             # draws per obstacle before giving up

    def __post_init__(self) -> None:
        for name in ('length', 'width', 'start_altitude', 'circle_radius_min',
                     'circle_radius_max', 'segment_length_min', 'segment_length_max',
                     'start_clearance'):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise FieldError(f'field settings: {name} must be finite, got {value}')
        for name in ('length', 'width', 'circle_radius_min', 'segment_length_min', 'max_draws'):
            if getattr(self, name) <= 0:
                raise FieldError(f'field settings: {name} must be > 0, got {getattr(self, name)}')
        for name in ('circle_count', 'segment_count', 'start_clearance'):
            if getattr(self, name) < 0:
                raise FieldError(f'field settings: {name} must be >= 0, got {getattr(self, name)}')
        if self.circle_radius_max < self.circle_radius_min:
            raise FieldError('field settings: circle_radius_max < circle_radius_min')
        if self.segment_length_max < self.segment_length_min:
            raise FieldError('field settings: segment_length_max < segment_length_min')


@dataclass(frozen=True)
class Field:
    """An obstacle field in the core frame; see the module docstring for the conventions.

    Start: origin, heading north (psi = 0), `start_altitude` [m] above ground. Goal: x >= length.
    """

    length: float                    # [m] goal line x = length
    width: float                     # [m] corridor y in [-width/2, width/2]
    start_altitude: float            # [m]
    obstacles: tuple[Obstacle, ...]  # ordered by id
    seed: int | None = None          # seed the field was generated from, if any

    def __post_init__(self) -> None:
        for name in ('length', 'width', 'start_altitude'):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise FieldError(f'field: {name} must be finite, got {value}')
        for name in ('length', 'width'):
            if getattr(self, name) <= 0.0:
                raise FieldError(f'field: {name} must be > 0 m, got {getattr(self, name)}')
        ordered = tuple(sorted(self.obstacles, key=lambda o: o.id))
        for a, b in zip(ordered[:-1], ordered[1:], strict=True):
            if a.id == b.id:
                raise FieldError(f'field: duplicate obstacle id {a.id}')
        object.__setattr__(self, 'obstacles', ordered)

    @property
    def corridor(self) -> tuple[float, float, float, float]:
        """Corridor box (x_min, y_min, x_max, y_max) [m]."""
        return (0.0, -self.width / 2, self.length, self.width / 2)

    def inside_corridor(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (N, 2 or 3), x north y east [m], lies inside the corridor."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        x_min, y_min, x_max, y_max = self.corridor
        return (p[:, 0] >= x_min) & (p[:, 0] <= x_max) & (p[:, 1] >= y_min) & (p[:, 1] <= y_max)

    def obstacle_set(self) -> ObstacleSet:
        """All obstacles of the field (the ground truth), packed for queries."""
        return ObstacleSet(self.obstacles)


def _start_distance(obstacle: Obstacle) -> float:
    """Least distance [m] from the start (origin) to the obstacle."""
    return float(ObstacleSet([obstacle]).min_clearance(np.zeros((1, 2)))[0])


def _place(settings: FieldSettings, rng: np.random.Generator,
           shape: Callable[[float, float], Obstacle]) -> Obstacle:
    """`shape(x, y)` at uniform corridor points until it keeps the start clearance."""
    for _ in range(settings.max_draws):
        x = rng.uniform(0.0, settings.length)
        y = rng.uniform(-settings.width / 2, settings.width / 2)
        obstacle = shape(x, y)
        if _start_distance(obstacle) >= settings.start_clearance:
            return obstacle
    raise FieldError(f'field settings: no obstacle placement keeps {settings.start_clearance} m '
                     f'from the start after {settings.max_draws} draws')


def _circle(obstacle_id: int, radius: float) -> Callable[[float, float], Circle]:
    return lambda x, y: Circle(obstacle_id, x, y, radius)


def _wall(obstacle_id: int, length: float, angle: float) -> Callable[[float, float], Segment]:
    dx, dy = length / 2 * math.cos(angle), length / 2 * math.sin(angle)
    return lambda x, y: Segment(obstacle_id, x - dx, y - dy, x + dx, y + dy)


def generate_field(rng: np.random.Generator, settings: FieldSettings = FieldSettings(),
                   seed: int | None = None) -> Field:
    """A random field drawn from rng (module docstring); `seed` is only recorded in the field."""
    obstacles = []
    for k in range(settings.circle_count):
        radius = rng.uniform(settings.circle_radius_min, settings.circle_radius_max)
        obstacles.append(_place(settings, rng, _circle(k, radius)))
    for k in range(settings.circle_count, settings.circle_count + settings.segment_count):
        length = rng.uniform(settings.segment_length_min, settings.segment_length_max)
        angle = rng.uniform(0.0, math.pi)
        obstacles.append(_place(settings, rng, _wall(k, length, angle)))
    return Field(settings.length, settings.width, settings.start_altitude, tuple(obstacles), seed)


def field_from_seed(seed: int, settings: FieldSettings = FieldSettings()) -> Field:
    """The field of `numpy.random.default_rng(seed)`; the same seed gives the same field."""
    return generate_field(np.random.default_rng(seed), settings, seed)


def obstacle_to_dict(obstacle: Obstacle) -> dict:
    """An obstacle as the plain mapping of the file format."""
    if isinstance(obstacle, Circle):
        return {'type': 'circle', 'id': obstacle.id, 'cx': float(obstacle.cx),
                'cy': float(obstacle.cy), 'radius': float(obstacle.radius)}
    return {'type': 'segment', 'id': obstacle.id, 'x0': float(obstacle.x0),
            'y0': float(obstacle.y0), 'x1': float(obstacle.x1), 'y1': float(obstacle.y1)}


def field_to_dict(field: Field) -> dict:
    """A field as the plain mapping of the file format."""
    return {'format': FORMAT_NAME, 'version': FORMAT_VERSION, 'length': float(field.length),
            'width': float(field.width), 'start_altitude': float(field.start_altitude),
            'seed': field.seed, 'obstacles': [obstacle_to_dict(o) for o in field.obstacles]}


def dump_field(field: Field) -> str:
    """The YAML text of a field (floats written exactly, so loading gives the same field)."""
    return yaml.safe_dump(field_to_dict(field), sort_keys=False)


def _check_keys(where: str, data: object, keys: tuple[str, ...]) -> Mapping:
    if not isinstance(data, Mapping):
        raise FieldError(f'{where}: expected a mapping, got {type(data).__name__}')
    unknown = [k for k in data if k not in keys]
    if unknown:
        raise FieldError(f'{where}: unknown key {unknown[0]!r} (allowed: {", ".join(keys)})')
    missing = [k for k in keys if k not in data]
    if missing:
        raise FieldError(f'{where}: missing key {missing[0]!r}')
    return data


def _number(where: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FieldError(f'{where}: expected a number, got {value!r}')
    if not math.isfinite(value):
        raise FieldError(f'{where}: must be finite, got {value}')
    return float(value)


def _integer(where: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise FieldError(f'{where}: expected an integer, got {value!r}')
    return int(value)


def _obstacle_from_dict(where: str, data: object) -> Obstacle:
    kind = data.get('type') if isinstance(data, Mapping) else None
    if kind not in _OBSTACLE_KEYS:
        raise FieldError(f'{where}.type: expected circle or segment, got {kind!r}')
    keys = _OBSTACLE_KEYS[kind]
    _check_keys(where, data, keys)
    obstacle_id = _integer(f'{where}.id', data['id'])
    values = [_number(f'{where}.{k}', data[k]) for k in keys[2:]]
    try:
        return Circle(obstacle_id, *values) if kind == 'circle' else Segment(obstacle_id, *values)
    except InvalidObstacleError as error:
        raise FieldError(f'{where}: {error}') from None


def field_from_dict(data: object, source: str = 'field') -> Field:
    """A field from the plain mapping of the file format, validated; errors name `source`."""
    top = _check_keys(source, data, _TOP_KEYS)
    if top['format'] != FORMAT_NAME:
        raise FieldError(f'{source}: format: expected {FORMAT_NAME!r}, got {top["format"]!r}')
    if top['version'] != FORMAT_VERSION:
        raise FieldError(f'{source}: version: expected {FORMAT_VERSION}, got {top["version"]!r}')
    length = _number(f'{source}: length', top['length'])
    width = _number(f'{source}: width', top['width'])
    altitude = _number(f'{source}: start_altitude', top['start_altitude'])
    seed = None if top['seed'] is None else _integer(f'{source}: seed', top['seed'])
    if not isinstance(top['obstacles'], list):
        raise FieldError(f'{source}: obstacles: expected a list, got '
                         f'{type(top["obstacles"]).__name__}')
    obstacles = tuple(_obstacle_from_dict(f'{source}: obstacles[{i}]', item)
                      for i, item in enumerate(top['obstacles']))
    try:
        return Field(length, width, altitude, obstacles, seed)
    except FieldError as error:
        raise FieldError(f'{source}: {error}') from None


def load_field(path: str | os.PathLike) -> Field:
    """Read and validate a field file (YAML); FieldError names the file and the key."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as error:
        raise FieldError(f'{source}: cannot read: {error.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise FieldError(f'{source}: not valid YAML: {" ".join(str(error).split())}') from None
    return field_from_dict(data, source)


def save_field(field: Field, path: str | os.PathLike, overwrite: bool = False) -> None:
    """Write a field file atomically (`mi_common.fileio.atomic_write`); an existing file is
    replaced only with overwrite, else FileExistsRefusedError."""
    text = dump_field(field).encode('utf-8')
    try:
        atomic_write(Path(path), lambda stream: stream.write(text), overwrite)
    except OSError as error:
        raise FieldError(f'{path}: cannot write: {error.strerror}') from None
