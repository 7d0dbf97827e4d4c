"""ROS messages -> YAML in the layout of `ros2 topic echo` (rosidl_runtime_py is not on PyPI).

Works on any rclpy message object through its `get_fields_and_field_types()`: fields in
declaration order, nested messages as indented mappings, arrays of primitives as YAML lists
(fixed-size numpy arrays and `array.array` sequences alike), sequences of messages as lists of
mappings. The text is what rosidl_runtime_py's `message_to_yaml` gives (PyYAML block style,
unlimited width), so the README's inspection steps read the same with `ros2` or `mi`.
"""

from __future__ import annotations

import array
import sys

import numpy as np
import yaml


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
