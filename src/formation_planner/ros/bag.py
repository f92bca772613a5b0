"""rosbag2 recordings in MCAP storage, with ``rosbags`` (no rclpy needed).

Two layouts, chosen by the name given to :class:`BagWriter`:

``run.mcap`` (a name ending in ``.mcap``)
    One MCAP file: Foxglove opens it, ``ros2 bag info run.mcap`` and ``ros2 bag play run.mcap`` read
    it, and so does ``rosbags.highlevel.AnyReader`` (message definitions and per-topic counts are in
    the file). ``formation-demo`` records this way.
``bag`` (any other name)
    A rosbag2 directory as ``ros2 bag record -s mcap -o bag`` makes it: ``bag/metadata.yaml`` plus
    the MCAP file ``bag/bag_0.mcap`` (which Foxglove opens); ``ros2 bag info bag`` reads the directory.

Serialisation is CDR (the bytes rclpy sends on the wire, so a recorder writes what it receives
unchanged). The readers here take either layout (older directories named ``*.mcap`` included) and
the ``.mcap`` file inside a directory.

Entry points
------------
:class:`BagWriter`
    Thread-safe writer: ``write(topic, msgtype, t_ns, cdr_bytes)``; connections are added on first use
    with the ROS 2 Jazzy definitions of ``rosbags.typesys``.
:func:`read_messages`
    ``(topic, msgtype, log_time_ns, message)`` in log-time order, messages deserialised by rosbags
    (attribute access like rclpy messages).
:func:`read_raw`
    The same with the raw CDR bytes.
:func:`topic_counts`
    ``{(topic, msgtype): count}`` of a recording.
"""

from __future__ import annotations

import os
import shutil
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Literal

#: rosbag2 metadata version written (Jazzy's rosbag2 writes 9).
BAG_VERSION: Literal[8, 9] = 9


class BagError(RuntimeError):
    """A recording that cannot be written or read (message names the path)."""


def typestore() -> Any:
    """The ROS 2 Jazzy type store of rosbags (falls back to the latest one if Jazzy is unknown)."""
    from rosbags.typesys import Stores, get_typestore

    store = getattr(Stores, "ROS2_JAZZY", None) or Stores.LATEST
    return get_typestore(store)


def prepare_output(path: Path, overwrite: bool) -> None:
    """Make room for a new recording at ``path`` (rosbags never overwrites).

    Raises
    ------
    BagError
        When ``path`` exists (and ``overwrite`` is false, or it is not a recording), or its directory
        cannot be created or written (naming the path and the reason).
    """
    try:
        if not path.exists():
            blocker = next((a for a in path.parents if a.exists() and not a.is_dir()), None)
            if blocker is not None:
                raise BagError(f"cannot create the recording {path}: {blocker} is a file, not a directory")
            path.parent.mkdir(parents=True, exist_ok=True)
            if not os.access(path.parent, os.W_OK | os.X_OK):
                raise BagError(f"cannot write a recording into {path.parent}: permission denied")
            return
        if not overwrite:
            raise BagError(f"{path} exists already (remove it, or pass --overwrite)")
        if path.is_dir() and (path / "metadata.yaml").exists():
            shutil.rmtree(path)
        elif path.is_file():
            path.unlink()
        else:
            raise BagError(f"{path} exists and is not a rosbag2 recording: not overwriting it")
    except OSError as ex:
        raise BagError(f"cannot create the recording {path}: {ex.strerror or ex}") from None


def _rename_storage_file(path: Path) -> None:
    """``path/<name>.mcap`` (rosbags' name) -> ``path/<name>_0.mcap`` (``ros2 bag record``'s), with the
    metadata's ``relative_file_paths`` and ``files`` updated to match."""
    import yaml

    src, dst = path / f"{path.name}.mcap", path / f"{path.name}_0.mcap"
    meta_path = path / "metadata.yaml"
    if not src.exists() or not meta_path.exists():
        return
    meta = yaml.safe_load(meta_path.read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = [dst.name if f == src.name else f for f in info["relative_file_paths"]]
    for f in info.get("files") or []:
        if f.get("path") == src.name:
            f["path"] = dst.name
    tmp = meta_path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
    os.replace(src, dst)
    os.replace(tmp, meta_path)


def single_file(path: Path) -> bool:
    """True when a recording at ``path`` is one MCAP file (the name ends in ``.mcap``)."""
    return path.suffix == ".mcap"


class BagWriter:
    """A rosbag2 MCAP recording being written (use as a context manager, or call :meth:`close`)."""

    def __init__(self, path: str | Path, overwrite: bool = False) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        self.path = Path(path)
        prepare_output(self.path, overwrite)
        # rosbags writes a directory: a single-file recording is written as <name>.partial/ and its
        # MCAP file moved to <name> on close
        self._dir = self.path.with_name(self.path.name + ".partial") if single_file(self.path) else self.path
        if self._dir != self.path and self._dir.exists():
            shutil.rmtree(self._dir, ignore_errors=True)  # left by a recorder that was killed
        self._store = typestore()
        try:
            self._writer = Writer(self._dir, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except (OSError, WriterError) as ex:
            raise BagError(
                f"cannot create the recording {self.path}: {getattr(ex, 'strerror', None) or ex}"
            ) from None
        self._connections: dict[tuple[str, str], Any] = {}
        self._lock = threading.Lock()
        self.counts: dict[str, int] = {}
        self.closed = False

    def has_type(self, msgtype: str) -> bool:
        return msgtype in self._store.types

    def write(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        """Write one CDR-serialised message received at ``t_ns`` (ns since the epoch)."""
        with self._lock:
            if self.closed:
                return
            key = (topic, msgtype)
            con = self._connections.get(key)
            if con is None:
                if msgtype not in self._store.types:
                    raise BagError(f"cannot record {topic}: message type {msgtype} unknown to rosbags")
                con = self._writer.add_connection(topic, msgtype, typestore=self._store)
                self._connections[key] = con
            try:
                self._writer.write(con, int(t_ns), bytes(data))
            except OSError as ex:
                raise BagError(f"cannot write to {self.path}: {ex.strerror or ex}") from None
            self.counts[topic] = self.counts.get(topic, 0) + 1

    @property
    def storage_file(self) -> Path:
        """The MCAP file of the recording once closed: the path itself, or ``<path>/<name>_0.mcap``."""
        return self.path if single_file(self.path) else self.path / f"{self.path.name}_0.mcap"

    def close(self) -> None:
        """Write the metadata and put the MCAP file in place (see the module docstring).

        Raises
        ------
        BagError
            When the recording cannot be completed (disk full...).
        """
        with self._lock:
            if not self.closed:
                self.closed = True
                try:
                    self._writer.close()
                    if self._dir == self.path:
                        _rename_storage_file(self.path)
                    else:
                        os.replace(self._dir / f"{self._dir.name}.mcap", self.path)
                        shutil.rmtree(self._dir)
                except OSError as ex:
                    raise BagError(
                        f"cannot complete the recording {self.path}: {ex.strerror or ex}"
                    ) from None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _reader(path: Path) -> Any:
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise BagError(f"no recording at {path}")
    return AnyReader([path], default_typestore=typestore())


def _read(
    path: str | Path, topics: Iterable[str] | None, decode: bool
) -> Iterator[tuple[str, str, int, Any]]:
    """``(topic, msgtype, log_time_ns, payload)`` in log-time order: CDR bytes, or (``decode``) the
    deserialised message."""
    p = Path(path)
    want = set(topics) if topics is not None else None
    try:
        with _reader(p) as r:
            cons = [c for c in r.connections if want is None or c.topic in want]
            if not cons:  # rosbags reads every connection when given none
                return
            for con, t, raw in r.messages(connections=cons):
                payload = r.deserialize(raw, con.msgtype) if decode else bytes(raw)
                yield con.topic, con.msgtype, int(t), payload
    except BagError:
        raise
    except Exception as ex:  # rosbags raises several types for unreadable files
        raise BagError(f"cannot read {p}: {ex}") from ex


def read_raw(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, log_time_ns, cdr_bytes)`` of a recording, in log-time order."""
    return _read(path, topics, decode=False)


def read_messages(
    path: str | Path, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, Any]]:
    """``(topic, msgtype, log_time_ns, message)`` of a recording, in log-time order."""
    return _read(path, topics, decode=True)


def topic_counts(path: str | Path) -> dict[tuple[str, str], int]:
    """``{(topic, msgtype): message count}`` of a recording."""
    p = Path(path)
    out: dict[tuple[str, str], int] = {}
    try:
        with _reader(p) as r:
            for c in r.connections:
                out[(c.topic, c.msgtype)] = out.get((c.topic, c.msgtype), 0) + int(c.msgcount)
    except BagError:
        raise
    except Exception as ex:
        raise BagError(f"cannot read {p}: {ex}") from ex
    return out
