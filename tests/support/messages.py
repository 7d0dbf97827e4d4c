"""Deterministic non-default message contents, for round-trip tests of any message type."""

from __future__ import annotations

import importlib
import itertools
from collections.abc import Iterator
from pathlib import Path

from rosidl_parser.definition import (
    AbstractGenericString,
    AbstractSequence,
    Array,
    BasicType,
    NamespacedType,
)

from mi_bringup.bag_io import PROJECT_INTERFACES

SOURCE_ROOT = Path(__file__).resolve().parents[2]
SEQUENCE_LENGTH = 2  # elements put into every unbounded or bounded sequence


def project_message_types() -> list[str]:
    """Every mi_interfaces message as `mi_interfaces/msg/Type`, from the source .msg files.

    The source tree, not the install: a message added but not yet built must fail the tests.
    """
    files = sorted((SOURCE_ROOT / 'src' / PROJECT_INTERFACES / 'msg').glob('*.msg'))
    return [f'{PROJECT_INTERFACES}/msg/{p.stem}' for p in files]


def _basic(type_name: str, counter: Iterator[int]):
    c = next(counter)
    if type_name == 'boolean':
        return True
    if type_name in ('float', 'double'):
        return c + 0.25  # exact in float32 too
    if type_name in ('octet', 'byte'):
        return bytes([c % 255 + 1])
    if type_name in ('char', 'uint8'):
        return c % 254 + 1
    if type_name.startswith('int'):
        return -(c % 100) - 1
    return c  # wider unsigned integers


def _value(slot, counter: Iterator[int]):
    if isinstance(slot, BasicType):
        return _basic(slot.typename, counter)
    if isinstance(slot, AbstractGenericString):
        return f'v{next(counter)}'
    if isinstance(slot, NamespacedType):
        cls = getattr(importlib.import_module('.'.join(slot.namespaces)), slot.name)
        return _fill(cls(), counter)
    if isinstance(slot, Array):
        return [_value(slot.value_type, counter) for _ in range(slot.size)]
    if isinstance(slot, AbstractSequence):
        return [_value(slot.value_type, counter) for _ in range(SEQUENCE_LENGTH)]
    raise TypeError(f'no filler for {slot!r}')


def _fill(msg, counter: Iterator[int]):
    for name, slot in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES, strict=True):
        setattr(msg, name, _value(slot, counter))
    return msg


def filled(cls: type, seed: int = 1):
    """An instance of message class `cls` with every leaf field set to a non-default value.

    Values depend only on `seed` and the field order, so two processes build equal messages.
    """
    return _fill(cls(), itertools.count(1000 * seed + 1))


def _default_paths(slot, value, path: str) -> list[str]:
    if isinstance(slot, NamespacedType):
        return default_fields(value, path)
    if isinstance(slot, (Array, AbstractSequence)):
        if len(value) == 0:
            return [path]
        return [p for i, item in enumerate(value)
                for p in _default_paths(slot.value_type, item, f'{path}[{i}]')]
    return [path] if value in (0, '', False, b'\x00') else []


def default_fields(msg, prefix: str = '') -> list[str]:
    """Paths of the leaf fields of `msg` that still hold their type's default (or are empty)."""
    names = msg.get_fields_and_field_types()
    return [p for name, slot in zip(names, msg.SLOT_TYPES, strict=True)
            for p in _default_paths(slot, getattr(msg, name),
                                    f'{prefix}.{name}' if prefix else name)]
