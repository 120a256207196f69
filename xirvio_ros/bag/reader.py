# Copyright 2026 xirvio_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Reading rosbag2 bags in log-time order with ``rosbags`` (Jazzy type store)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Qos
from xirvio_ros.core.errors import listed, XirvioError
from xirvio_ros.messages.convert import check_tf_message
from xirvio_ros.messages.typestore import TF_MESSAGE, TYPESTORE


#: How far [ns] a message's log time may lie outside the span ``metadata.yaml`` gives.
LOG_TIME_SLACK_NS = 1_000_000_000


@dataclass
class BagReads:
    """How many times this process opened a bag, and how many passes over messages it began."""

    opened: int = 0
    passes: int = 0


#: The counts of every :class:`BagReader` (and so of every function here) since start: replay,
#: for one, opens its bag and reads it once.
BAG_READS = BagReads()


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: type, message count and the QoS its publishers offered."""

    name: str
    msgtype: str
    count: int
    qos: list[Qos]


def _open(path: Path) -> AnyReader:
    if not (path / 'metadata.yaml').is_file():
        raise XirvioError(f'{path}: not a rosbag2 folder (no metadata.yaml)')
    try:
        reader = AnyReader([path], default_typestore=TYPESTORE)
        BAG_READS.opened += 1
        reader.open()
    except (AnyReaderError, OSError, ValueError) as exc:
        raise XirvioError(f'{path}: unreadable bag ({exc})') from exc
    except Exception as exc:  # rosbags parses damaged storage into any error (OverflowError...)
        raise XirvioError(
            f'{path}: unreadable bag: its storage file is damaged ({_first_line(exc)})'
        ) from exc
    return reader


def _first_line(exc: BaseException) -> str:
    """Return ``Type: first line`` of ``exc``, at most 200 characters."""
    text = str(exc).strip()
    detail = f'{type(exc).__name__}: {text.splitlines()[0]}' if text else type(exc).__name__
    return detail if len(detail) <= 200 else detail[:197] + '...'


class BagReader:
    """
    One open bag: its topics, and passes over its messages in log-time order.

    Use it as a context manager; it is opened once, however many passes are made.

    Raises
    ------
    XirvioError
        On a folder that is not a readable bag, or a topic it does not have.

    """

    def __init__(self, path: str | Path) -> None:
        """Open the bag at ``path`` and read its topics."""
        self.path = Path(path)
        self._reader = _open(self.path)
        self.topics: dict[str, BagTopic] = {}
        for conn in self._reader.connections:
            qos = list(getattr(conn.ext, 'offered_qos_profiles', []))
            prev = self.topics.get(conn.topic)
            count = conn.msgcount + (prev.count if prev else 0)
            self.topics[conn.topic] = BagTopic(conn.topic, conn.msgtype, count, qos)

    def __enter__(self) -> BagReader:
        """Return the open bag."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the bag."""
        self.close()

    def close(self) -> None:
        """Close the bag."""
        self._reader.close()

    def _connections(self, topics: Sequence[str]) -> list[Any]:
        require_topics(self.path, topics, {c.topic for c in self._reader.connections})
        return [c for c in self._reader.connections if not topics or c.topic in topics]

    def _records(self, topics: Sequence[str]) -> Iterator[tuple[Any, int, bytes]]:
        """
        Yield the storage's ``(connection, log_time_ns, cdr_bytes)`` of ``topics``.

        Raises
        ------
        XirvioError
            When the storage file cannot be parsed, or a complete pass yields fewer messages
            on a topic than ``metadata.yaml`` lists (damaged records are skipped silently by
            the storage reader); both name the bag and the topics.

        """
        conns = self._connections(topics)
        wanted = sorted({c.topic for c in conns})
        seen = dict.fromkeys(wanted, 0)
        records = iter(self._reader.messages(connections=conns))
        BAG_READS.passes += 1
        while True:
            try:
                conn, t_ns, raw = next(records)
            except StopIteration:
                break
            except Exception as exc:  # rosbags parses damaged storage into any error
                raise XirvioError(
                    f'{self.path}: the storage file is damaged: reading {", ".join(wanted)} '
                    f'after {sum(seen.values())} messages failed ({_first_line(exc)}); record '
                    'or convert the bag again'
                ) from exc
            self._check_log_time(conn.topic, int(t_ns))
            seen[conn.topic] += 1
            yield conn, int(t_ns), raw
        for topic, count in seen.items():
            listed = self.topics[topic].count
            if count < listed:
                raise XirvioError(
                    f'{self.path}: {topic}: read {count} of the {listed} messages metadata.yaml '
                    'lists; the storage file is damaged (record or convert the bag again)'
                )

    def _check_log_time(self, topic: str, t_ns: int) -> None:
        """
        Refuse a log time outside a ROS 2 time, or outside the bag's span in ``metadata.yaml``.

        A stamp of -5 ns in a 2011 bag cannot be written again (rosbags: "can't convert
        negative int to unsigned") and would make ``xirvio play`` sleep 41 years before the
        next message. The span is ``starting_time`` plus ``duration``, with
        :data:`LOG_TIME_SLACK_NS` on either side; a bag whose ``metadata.yaml`` lists no
        messages has none to compare with (its counts are checked after the pass).

        Raises
        ------
        XirvioError
            ``BAG: TOPIC: a message logged at T ns ...``, naming the range.

        """
        where = f'{self.path}: {topic}: a message logged at {t_ns} ns'
        if not 0 <= t_ns < 2**63:
            raise XirvioError(
                f'{where}, outside 0 .. 2^63 - 1 ns (a ROS 2 time); the bag is damaged: record or '
                'convert it again'
            )
        start, end = self._reader.start_time, self._reader.end_time
        if start <= end and not start - LOG_TIME_SLACK_NS <= t_ns <= end + LOG_TIME_SLACK_NS:
            raise XirvioError(
                f'{where}, outside the {(end - start) * 1e-9:.3f} s from {start} ns that '
                'metadata.yaml gives the bag (starting_time and duration); the bag is damaged: '
                'record or convert it again (ros2 bag reindex rewrites metadata.yaml)'
            )

    def messages(self, topics: Sequence[str] = ()) -> Iterator[tuple[str, int, Any]]:
        """
        Yield ``(topic, log_time_ns, message)`` (only ``topics`` if given).

        Raises
        ------
        XirvioError
            Also on damaged storage (see :meth:`_records`), on a message that does not
            deserialise as its topic's type, and on a ``tf2_msgs/TFMessage`` whose transforms
            are not finite with a unit quaternion (naming the bag, the topic and the frames).

        """
        for conn, t_ns, raw in self._records(topics):
            try:
                msg = self._reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # AnyReaderError, or anything a damaged CDR buffer raises
                raise XirvioError(
                    f'{self.path}: {conn.topic}: the message logged at {t_ns} ns is not a valid '
                    f'{conn.msgtype} ({_first_line(exc)}); the bag is damaged'
                ) from exc
            if conn.msgtype == TF_MESSAGE:
                check_tf_message(msg, f'{self.path}: {conn.topic}')
            yield conn.topic, t_ns, msg

    def raw_messages(self, topics: Sequence[str] = ()) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield ``(topic, msgtype, log_time_ns, cdr_bytes)``, not deserialised."""
        for conn, t_ns, raw in self._records(topics):
            yield conn.topic, conn.msgtype, t_ns, bytes(raw)


def bag_topics(path: str | Path) -> dict[str, BagTopic]:
    """Return the topics of the bag at ``path``."""
    with BagReader(path) as reader:
        return reader.topics


def bag_custom_data(path: str | Path) -> dict[str, str]:
    """
    Return the ``custom_data`` of a rosbag2's ``metadata.yaml`` (empty when it has none).

    Raises
    ------
    XirvioError
        On a folder without a readable ``metadata.yaml``.

    """
    from ruamel.yaml import YAML, YAMLError

    meta = Path(path) / 'metadata.yaml'
    try:
        doc = YAML(typ='safe').load(meta.read_text())
    except (OSError, YAMLError) as exc:
        raise XirvioError(f'{meta}: unreadable bag metadata ({exc})') from exc
    info = (doc or {}).get('rosbag2_bagfile_information', {}) if isinstance(doc, dict) else {}
    data = info.get('custom_data') or {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


def iter_messages(path: str | Path, topics: Sequence[str] = ()) -> Iterator[tuple[str, int, Any]]:
    """
    Yield ``(topic, log_time_ns, message)`` in log-time order (only ``topics`` if given).

    Raises
    ------
        XirvioError: on a folder that is not a readable bag, or a topic it does not have.

    """
    with BagReader(path) as reader:
        yield from reader.messages(topics)


def iter_raw(
    path: str | Path, topics: Sequence[str] = ()
) -> Iterator[tuple[str, str, int, bytes]]:
    """
    Yield ``(topic, msgtype, log_time_ns, cdr_bytes)`` in log-time order, not deserialised.

    Raises
    ------
    XirvioError
        On a folder that is not a readable bag, or a topic it does not have.

    """
    with BagReader(path) as reader:
        yield from reader.raw_messages(topics)


def read_topics(path: str | Path, topics: Sequence[str] = ()) -> dict[str, list[tuple[int, Any]]]:
    """All messages per topic as ``(log_time_ns, message)`` lists (for small bags and tests)."""
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
    for topic, t_ns, msg in iter_messages(path, topics):
        out.setdefault(topic, []).append((t_ns, msg))
    return out


def require_topics(bag: str | Path, wanted: Sequence[str], have: Iterable[str]) -> None:
    """
    Refuse ``wanted`` topics that the bag does not have, naming the ones it has.

    Raises
    ------
    XirvioError
        ``BAG: no topic A, B (topics: ...)``.

    """
    have = set(have)
    missing = [t for t in wanted if t not in have]
    if missing:
        raise XirvioError(f'{bag}: no topic {listed(missing)} (topics: {listed(sorted(have))})')
