# Copyright 2026 The wheelflat_ros Authors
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

"""The messages of a bag that was never closed, read from its storage file.

A recorder that was killed leaves a bag directory without metadata.yaml
(which is written on close) but with the messages it had flushed: an MCAP
file without its summary, possibly cut in the middle of a record, or a
sqlite3 database whose last transaction was never committed.  rosbag2 and
rosbags refuse such a bag until ``ros2 bag reindex`` rebuilds its
metadata; :func:`scan` reads it directly (MCAP with the ``mcap`` package's
stream reader, which needs no summary, up to the last whole record; sqlite3
with the standard library, which rolls the open transaction back), so that
``bag-info`` and :func:`.reader.read` still show what was recorded.
"""

from pathlib import Path
import sqlite3
from typing import Dict, Iterator, List, NamedTuple, Tuple


class Unfinished(NamedTuple):
    """The storage file of an unfinished bag and what it holds."""

    storage: str                          # 'mcap' or 'sqlite3'
    file: Path
    types: Dict[str, str]                 # topic -> message type
    messages: List[Tuple[str, int, bytes]]  # (topic, receive time ns, CDR bytes), in file order
    cut: bool                             # the file ends inside a record (lost)


def storage_file(path: Path):
    """Return the single ``*.mcap`` or ``*.db3`` file of the bag directory ``path``, or None."""
    files = sorted(path.glob('*.mcap')) + sorted(path.glob('*.db3'))
    return files[0] if len(files) == 1 else None


def _scan_mcap(file: Path) -> Tuple[Dict[str, str], List[Tuple[str, int, bytes]], bool]:
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    schemas: Dict[int, str] = {}
    channels: Dict[int, Tuple[str, str]] = {}
    messages: List[Tuple[str, int, bytes]] = []
    cut = False
    with open(file, 'rb') as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ''))
                elif isinstance(record, Message) and record.channel_id in channels:
                    messages.append((channels[record.channel_id][0], record.log_time,
                                     bytes(record.data)))
        except (McapError, EOFError, ValueError, OSError):
            cut = True                    # a record cut by the kill: what came before stands
    return dict(channels.values()), messages, cut


def _scan_sqlite3(file: Path) -> Tuple[Dict[str, str], List[Tuple[str, int, bytes]], bool]:
    connection = sqlite3.connect(f'file:{file}', uri=True)
    try:
        topics = {tid: (name, msgtype) for tid, name, msgtype in
                  connection.execute('SELECT id, name, type FROM topics')}
        rows = connection.execute('SELECT topic_id, timestamp, data FROM messages ORDER BY id')
        messages = [(topics[tid][0], int(ns), bytes(data)) for tid, ns, data in rows
                    if tid in topics]
    finally:
        connection.close()
    return dict(topics.values()), messages, False


def scan(path: Path) -> Unfinished:
    """Read the unfinished bag at ``path``; raise ValueError if it has no single storage file."""
    file = storage_file(path)
    if file is None:
        raise ValueError('no metadata.yaml and no single .mcap or .db3 file in it')
    try:
        if file.suffix == '.mcap':
            return Unfinished('mcap', file, *_scan_mcap(file))
        return Unfinished('sqlite3', file, *_scan_sqlite3(file))
    except sqlite3.Error as exc:
        raise ValueError(f'{file.name}: {exc}') from None


def messages_of(bag: Unfinished, topics) -> Iterator[Tuple[str, int, bytes]]:
    """Yield the messages of ``topics`` in receive-time order (as a reader would)."""
    wanted = set(topics)
    chosen = [m for m in bag.messages if m[0] in wanted]
    chosen.sort(key=lambda m: m[1])
    return iter(chosen)
