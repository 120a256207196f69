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

"""
The one rosbag2 writer set-up: Jazzy's bag version, the storage, the project's type store.

kitti2bag, ``xirvio replay -o`` and the recorder of the live runs open their bags with
:func:`open_writer` and add their topics with :func:`add_topic`; the caller writes inside an
atomic output folder (:func:`xirvio_ros.files.folders.atomic_dir`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from xirvio_ros.messages import typestore as ts


#: The storages a bag can be written in, by the name the CLI takes.
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
#: rosbag2's metadata version of Jazzy (rosbags needs it named).
BAG_VERSION = 9


def open_writer(path: str | Path, storage: str = 'mcap', compress: bool = False) -> Writer:
    """Return a (not yet opened) rosbags ``Writer`` of a Jazzy bag at ``path``."""
    writer = Writer(Path(path), version=BAG_VERSION, storage_plugin=STORAGES[storage])
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    return writer


def add_topic(writer: Writer, topic: str, msgtype: str, qos: list[Any] | None = None) -> Any:
    """Add ``topic`` of ``msgtype`` (offered ``qos``, default: reliable, volatile)."""
    return writer.add_connection(
        topic, msgtype, typestore=ts.TYPESTORE, offered_qos_profiles=qos or [ts.QOS_DEFAULT]
    )
