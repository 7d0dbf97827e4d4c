"""ROS messages <-> YAML in the layout of `ros2 topic echo/pub` (no rosidl_runtime_py on PyPI).

Works on any rclpy message object through its `get_fields_and_field_types()`: fields in
declaration order, nested messages as indented mappings, arrays of primitives as YAML lists
(fixed-size numpy arrays and `array.array` sequences alike), sequences of messages as lists of
mappings. The text is what rosidl_runtime_py's `message_to_yaml` gives (PyYAML block style,
unlimited width), so the README's inspection steps read the same with `ros2` or `mi`.
`set_message_fields` is the way back, for `mi topic pub`.
"""

from __future__ import annotations

import array
import sys

import numpy as np
import yaml

from mi_common.errors import MiError


def is_message(value: object) -> bool:
    """True for an rclpy message instance (generated classes have this class method)."""
    return hasattr(type(value), 'get_fields_and_field_types')


def _plain(value: object) -> object:
    if is_message(value):
        return message_to_dict(value)
    if isinstance(value, np.ndarray | array.array):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):  # `byte` fields: characters, as rosidl_runtime_py shows them
        return ''.join(chr(c) for c in value)
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def message_to_dict(msg: object) -> dict:
    """A message as plain Python data (dict in field order, lists, numbers, strings)."""
    return {name: _plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}


def message_to_yaml(msg: object) -> str:
    """YAML text of one message, as `ros2 topic echo` prints it (without the `---` line)."""
    return yaml.dump(message_to_dict(msg), allow_unicode=True, width=sys.maxsize,
                     default_flow_style=False, sort_keys=False)


class MessageYamlError(MiError):
    """YAML data that does not fit a message type (unknown field, wrong value type)."""


_INTEGERS = {f'{s}int{b}' for s in ('', 'u') for b in (8, 16, 32, 64)} | {'char'}
_FLOATS = {'float', 'double', 'float32', 'float64', 'long double'}


def _element_type(field_type: str) -> tuple[str, bool]:
    """('pkg/Type' or primitive, is_array) of a field type of get_fields_and_field_types()."""
    if field_type.startswith('sequence<'):
        return field_type[len('sequence<'):-1].split(',')[0].strip(), True
    if field_type.endswith(']'):
        return field_type[:field_type.rindex('[')], True
    return field_type, False


def _primitive(value: object, base: str, where: str) -> object:
    base = base.split('<')[0]  # bounded strings: string<10>
    if base == 'boolean':
        if isinstance(value, bool):
            return value
    elif base in _INTEGERS:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif base in _FLOATS:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif base in ('string', 'wstring'):
        if isinstance(value, str):
            return value
    elif base in ('octet', 'byte'):
        if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 256:
            return bytes([value])
        if isinstance(value, str) and len(value) == 1:
            return value.encode('latin-1')
    else:
        raise MessageYamlError(f'{where}: unsupported field type {base}')
    raise MessageYamlError(f'{where}: {value!r} is not a valid {base}')


def set_message_fields(msg: object, data: dict | None, where: str = '') -> object:
    """Fill `msg` from plain data (a YAML mapping, as `ros2 topic pub` takes); returns `msg`.

    Fields not named keep their defaults; numbers are converted to the field's float type.
    """
    from mi_bringup.conversions import message_class

    if data is None:
        return msg
    if not isinstance(data, dict):
        raise MessageYamlError(f'{where or "message"}: expected a mapping of fields, '
                               f'got {data!r}')
    types = msg.get_fields_and_field_types()
    for name, value in data.items():
        path = f'{where}.{name}' if where else str(name)
        if name not in types:
            raise MessageYamlError(f'{path}: {type(msg).__name__} has no such field '
                                   f'(fields: {", ".join(types)})')
        base, is_array = _element_type(types[name])
        if is_array:
            if not isinstance(value, list):
                raise MessageYamlError(f'{path}: expected a list')
            if '/' in base:
                package, _, type_name = base.partition('/')
                cls = message_class(f'{package}/msg/{type_name}')
                items = [set_message_fields(cls(), v, f'{path}[{k}]')
                         for k, v in enumerate(value)]
            else:
                items = [_primitive(v, base, f'{path}[{k}]') for k, v in enumerate(value)]
            try:
                setattr(msg, name, items)
            except (AssertionError, TypeError, ValueError) as error:
                raise MessageYamlError(f'{path}: {error}') from None
        elif '/' in base:
            set_message_fields(getattr(msg, name), value, path)
        else:
            setattr(msg, name, _primitive(value, base, path))
    return msg
