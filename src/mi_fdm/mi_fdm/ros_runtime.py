"""ROS node support shared by every node: parameters from settings dataclasses, and a ROS
context whose SIGINT/SIGTERM ask the owner to stop instead of tearing rclpy down.

Tools that must finish cleanly on a signal (the bag recorder finalizes its file, the player waits
for acknowledgements) poll the returned event between `spin_once` calls and shut down themselves.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import fields, replace
from typing import TypeVar

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from mi_fdm.errors import MiError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SettingsT = TypeVar('SettingsT')


@contextmanager
def ros_session(args: Sequence[str] | None = None) -> Iterator[tuple[Context, threading.Event]]:
    """Yield an initialised context and an event set by SIGINT/SIGTERM; shut down on exit."""
    stop = threading.Event()
    context = Context()
    rclpy.init(args=list(args) if args is not None else None, context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in STOP_SIGNALS}
    try:
        yield context, stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if context.ok():
            context.try_shutdown()


def settings_from_parameters(node: Node, defaults: SettingsT) -> SettingsT:
    """Declare one ROS parameter per field of a settings dataclass (tuples as string arrays).

    Raises MiError naming the parameter when a given value has the wrong type, or when the
    settings dataclass rejects the values.
    """
    values = {}
    for field in fields(defaults):
        default = getattr(defaults, field.name)
        try:
            if isinstance(default, tuple):  # an empty list would be typed as a byte array
                value = node.declare_parameter(field.name, Parameter.Type.STRING_ARRAY).value
                values[field.name] = default if value is None else tuple(value)
            else:
                values[field.name] = node.declare_parameter(field.name, default).value
        except ParameterException as error:
            raise MiError(f'parameter {field.name}: {error}') from None
    return replace(defaults, **values)


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """main() of a node: init, build the node, spin until Ctrl-C/SIGTERM, shut down quietly.

    A node that cannot start (MiError: bad parameter, bad file) logs one line and returns 1.
    A callback cut short by the shutdown itself is not an error: the exit status is then 0.
    """
    rclpy.init(args=list(args) if args is not None else None)
    try:
        node = make_node()
    except (MiError, ParameterException) as error:
        name = os.path.basename(sys.argv[0]) or 'node'
        rclpy.logging.get_logger(name).error(f'cannot start: {error}')
        rclpy.try_shutdown()
        return 1
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real failure, not the shutdown interrupting a callback
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
