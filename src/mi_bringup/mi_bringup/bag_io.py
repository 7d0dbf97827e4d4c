"""rosbag2 directories with MCAP storage, read and written through `rosbags` (no rclpy).

Bags follow ROS 2 Jazzy/Kilted conventions: metadata version 9, storage `mcap`, serialization
`cdr`, per-topic `offered_qos_profiles`, MCAP profile `ros2` with `ros2msg` schemas and message
indexes (so `ros2 bag play` and `mcap-ros2-support` read them). Payloads are the serialized CDR
bytes exactly as received; nothing is deserialized on the way in or out. Timestamps are integer
nanoseconds (rosbag2 convention: receive time, system clock, since the epoch).
"""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml
from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from mi_common.errors import MiError

METADATA_VERSION = 9
STORAGE = 'mcap'
SERIALIZATION = 'cdr'
PROJECT_INTERFACES = 'mi_interfaces'
# Files a bag directory may hold; anything else means the directory is not a bag and is kept.
_BAG_FILE_NAMES = ('metadata.yaml', 'metadata.yaml.tmp')
_BAG_FILE_SUFFIXES = ('.mcap', '.db3', '.zstd')


class BagError(MiError):
    """A bag cannot be created, read or written (bad path, missing or damaged files, bad type)."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, type (`pkg/msg/Type`), message count, offered QoS profiles."""

    name: str
    msgtype: str
    count: int
    offered_qos: tuple[Qos, ...]


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag; times in [ns] since the epoch, duration in [ns] (last minus first)."""

    path: Path
    storage: str
    version: int
    message_count: int
    start_ns: int
    duration_ns: int
    topics: tuple[TopicInfo, ...]


def absolute_topic(name: str) -> str:
    """Topic name with its leading slash (`state` -> `/state`), as the graph and bags list it."""
    return name if name.startswith('/') else f'/{name}'


def interface_msg_dir(package: str = PROJECT_INTERFACES) -> Path:
    """Directory of a package's installed `.msg` files, found through the ament index.

    Searches AMENT_PREFIX_PATH, then the running interpreter's prefix (the pip environment), then
    this source tree's `src/<package>/msg` as the fallback for an uninstalled checkout.
    """
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in map(Path, prefixes):
        marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        msg_dir = prefix / 'share' / package / 'msg'
        if marker.is_file() and msg_dir.is_dir():
            return msg_dir
    source = Path(__file__).resolve().parents[2] / package / 'msg'
    if source.is_dir():
        return source
    raise BagError(f'cannot find the .msg files of {package} (not in the ament index, no source)')


def project_typestore() -> Typestore:
    """Typestore of ROS 2 Kilted (Jazzy-compatible) plus the project's messages (.msg text)."""
    store = get_typestore(Stores.ROS2_KILTED)
    types = {}
    for path in sorted(interface_msg_dir().glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'{PROJECT_INTERFACES}/msg/{path.stem}'))
    store.register(types)
    return store


def _remove_bag_dir(path: Path) -> None:
    """Delete an existing bag directory; refuse when it holds anything a bag does not."""
    if not path.is_dir():
        raise BagError(f'{path} exists and is not a directory; not overwriting it')
    foreign = [p.name for p in path.iterdir() if p.is_dir() or not (
        p.name in _BAG_FILE_NAMES or p.suffix in _BAG_FILE_SUFFIXES)]
    if foreign:
        raise BagError(f'{path} does not look like a bag directory (holds {foreign[0]!r}); '
                       'not overwriting it')
    shutil.rmtree(path)


class BagWriter:
    """Writes serialized messages into a new rosbag2 directory (MCAP storage, metadata v9).

    Use as a context manager or call `close()`: only a closed bag has its `metadata.yaml`.
    """

    def __init__(self, path: str | os.PathLike, *, overwrite: bool = False,
                 typestore: Typestore | None = None) -> None:
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            if not overwrite:
                raise BagError(f'{self.path} exists already; choose a new path or overwrite it '
                               '(mi bag record --overwrite)')
            _remove_bag_dir(self.path)
        self._typestore = typestore or project_typestore()
        self._writer = Writer(self.path, version=METADATA_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except (WriterError, OSError) as error:
            raise BagError(f'cannot create bag {self.path}: {error}') from None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = ()) -> None:
        """Declare a topic before writing to it; `msgtype` as `pkg/msg/Type`."""
        if topic in self._connections:
            raise BagError(f'topic {topic} was already added to bag {self.path}')
        if msgtype not in self._typestore.fielddefs:
            raise BagError(f'message type {msgtype} of topic {topic} is unknown to the bag '
                           'typestore (ROS 2 Kilted + mi_interfaces)')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, serialization_format=SERIALIZATION,
            offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message, unchanged, at `timestamp_ns` [ns]."""
        try:
            connection = self._connections[topic]
        except KeyError:
            raise BagError(f'topic {topic} was not added to bag {self.path}') from None
        self._writer.write(connection, timestamp_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the MCAP file (summary, indexes) and write metadata.yaml atomically."""
        if self._writer.storage is not None:
            self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _open_reader(path: Path) -> tuple[Reader, dict]:
    """Open a bag for reading, with its parsed metadata; every failure is one BagError."""
    if not path.is_dir():
        raise BagError(f'{path} is not a bag directory' if path.exists()
                       else f'bag {path} does not exist')
    metadata_path = path / 'metadata.yaml'
    if not metadata_path.is_file():
        raise BagError(f'bag {path} has no metadata.yaml (not a bag, or recording never finished)')
    try:
        metadata = yaml.safe_load(metadata_path.read_text())['rosbag2_bagfile_information']
        storage = metadata['storage_identifier']
    except Exception as error:  # any malformed YAML or layout is the same user-facing problem
        raise BagError(f'bag {path} has an unreadable metadata.yaml: {_one_line(error)}') from None
    if storage != STORAGE:
        raise BagError(f'bag {path} uses storage {storage!r}; only {STORAGE!r} is supported')
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # rosbags raises many types for damaged files; all mean one thing
        raise BagError(f'cannot read bag {path}: {_one_line(error)}') from None
    return reader, metadata


def _one_line(error: BaseException) -> str:
    text = ' '.join(str(error).split())
    return f'{type(error).__name__}: {text}' if text else type(error).__name__


def read_info(path: str | os.PathLike) -> BagInfo:
    """Summary of the bag at `path`; raises BagError for a missing, truncated or corrupt bag."""
    bag = Path(path)
    reader, metadata = _open_reader(bag)
    try:
        topics = tuple(
            TopicInfo(c.topic, c.msgtype, c.msgcount, tuple(c.ext.offered_qos_profiles))
            for c in reader.connections)
        count = reader.message_count
        start = reader.start_time if count else 0
        duration = max(reader.duration - 1, 0) if count else 0
    finally:
        reader.close()
    return BagInfo(bag, STORAGE, metadata['version'], count, start, duration, topics)


def read_messages(path: str | os.PathLike, topics: Iterable[str] = ()
                  ) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield `(topic, msgtype, timestamp_ns, cdr_bytes)` in time order, optionally some topics.

    A file that turns out damaged while reading raises BagError, after the messages before it.
    """
    bag = Path(path)
    wanted = set(topics)
    reader, _ = _open_reader(bag)
    try:
        unknown = wanted - {c.topic for c in reader.connections}
        if unknown:
            raise BagError(f'bag {bag} has no topic {sorted(unknown)[0]}')
        connections = [c for c in reader.connections if not wanted or c.topic in wanted]
        messages = reader.messages(connections)
        while True:
            try:
                connection, timestamp, data = next(messages)
            except StopIteration:
                return
            except Exception as error:  # damaged chunk or index, see _open_reader
                raise BagError(f'cannot read bag {bag}: {_one_line(error)}') from None
            yield connection.topic, connection.msgtype, timestamp, data
    finally:
        reader.close()
