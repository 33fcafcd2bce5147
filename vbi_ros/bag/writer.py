"""Writing a rosbag2 MCAP bag directory with the ``mcap`` library's :class:`~mcap.writer.Writer`.

What :class:`BagWriter` produces is what ``ros2 bag record -s mcap`` (Jazzy) writes:

* the directory ``<name>/`` with ``<name>_0.mcap`` and ``metadata.yaml``
  (:mod:`vbi_ros.bag.metadata`);
* MCAP header profile ``ros2``; one schema per message type, name ``pkg/msg/Type``,
  encoding ``ros2msg``, data :func:`~vbi_ros.bag.definitions.message_definition`;
* one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles``
  (:mod:`vbi_ros.bag.qos`) and ``topic_type_hash`` (``RIHS01_<sha256>``);
* messages in chunks (``zstd``, ``lz4`` or uncompressed) with message indexes, chunk
  indexes, repeated schemas and channels, statistics, summary offsets, summary and
  data-section CRCs, and the ``rosbag2`` metadata record.

Every finished chunk goes to the OS at once (unbuffered writes), so after a SIGKILL of the
writer every chunk finished so far is on disk and :func:`~vbi_ros.bag.recover.recover_bag`
rescues it.
"""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from mcap.writer import CompressionType, Writer

from .definitions import TYPE_HASH_METADATA_KEY, message_definition, type_hash
from .errors import BagError
from .metadata import METADATA_FILE, METADATA_RECORD, METADATA_RECORD_KEY, TopicInfo, format_metadata
from .qos import QOS_METADATA_KEY, format_qos_profiles

__all__ = ["BagWriter", "DEFAULT_CHUNK_SIZE", "COMPRESSIONS"]

#: MCAP C++ library default (rosbag2's default McapWriterOptions::chunkSize), bytes
DEFAULT_CHUNK_SIZE = 768 * 1024
COMPRESSIONS = ("zstd", "lz4", "none")
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: the MCAP header's ``library`` field
LIBRARY = "vbi_ros.bag (mcap python)"
#: messages between two looks at the wall clock for ``flush_period``
_FLUSH_CHECK_EVERY = 64


class _UnbufferedSink:
    """What the mcap Writer writes to: every write goes to the OS at once (a finished chunk
    survives a SIGKILL of the writer)."""

    def __init__(self, path: Path):
        self._f = open(path, "xb", buffering=0)

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = self._f.write(view)
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._f.close()


class BagWriter:
    """Writes one rosbag2 MCAP bag directory.

    >>> w = BagWriter("out/run1", compression="zstd")
    >>> cid = w.add_topic("/vehicle/body/imu", "sensor_msgs/msg/Imu", qos_profiles=[...])
    >>> w.write(cid, log_time_ns, cdr_bytes, publish_time_ns, sequence)
    >>> w.close()          # finishes the MCAP, writes metadata.yaml

    The directory must not exist (``BagError``).  ``flush_period`` (s, wall clock) closes
    the current chunk at least that often so a killed writer loses at most that much.
    """

    def __init__(self, path: Path | str, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_period: float = 1.0, custom_data: Mapping[str, str] | None = None):
        self.path = Path(path)
        if compression not in _COMPRESSION:
            raise BagError(self.path, f"unknown compression {compression!r}; allowed: {', '.join(COMPRESSIONS)}")
        if os.path.lexists(self.path):
            raise BagError(self.path, "output path already exists; refusing to overwrite it")
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(self.path, f"cannot create the bag directory: {exc.strerror or exc}") from None
        self.compression = compression
        self.file_name = f"{self.path.name}_0.mcap"
        self.file_path = self.path / self.file_name
        self._sink = _UnbufferedSink(self.file_path)
        self._writer = Writer(self._sink, chunk_size=chunk_size, compression=_COMPRESSION[compression],
                              enable_crcs=True, enable_data_crcs=True)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        self._by_channel: dict[int, TopicInfo] = {}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.flush_period = flush_period
        self._last_flush = time.monotonic()
        self.custom_data = dict(custom_data or {})
        self.closed = False

    def add_topic(self, name: str, type_name: str, qos_profiles: Sequence[Mapping[str, Any]] = (),
                  type_description_hash: str | None = None, definition: str | None = None,
                  schema_encoding: str = "ros2msg") -> int:
        """Register a topic (channel); returns its channel id.  ``definition`` defaults to
        :func:`message_definition` and ``type_description_hash`` to :func:`type_hash`."""
        if name in self.topics:
            return self.topics[name].channel_id
        if type_name not in self._schemas:
            if definition is None:
                definition = message_definition(type_name)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=schema_encoding if definition else "", data=definition.encode())
        if type_description_hash is None:
            type_description_hash = type_hash(type_name)
        profiles = [dict(q) for q in qos_profiles]
        cid = self._writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={QOS_METADATA_KEY: format_qos_profiles(profiles),
                      TYPE_HASH_METADATA_KEY: type_description_hash})
        info = TopicInfo(name, type_name, profiles, type_description_hash, channel_id=cid)
        self.topics[name] = info
        self._by_channel[cid] = info
        return cid

    def write(self, channel_id: int, log_time: int, data: bytes, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message; times in ns (``publish_time`` defaults to
        ``log_time``), ``sequence`` is kept modulo 2**32 (MCAP's uint32 field)."""
        log_time = int(log_time)
        # positional: mcap's Writer.add_message(channel_id, log_time, data, publish_time, sequence)
        self._writer.add_message(channel_id, log_time, data, log_time if publish_time is None else int(publish_time),
                                 int(sequence) & 0xFFFFFFFF)
        self._by_channel[channel_id].message_count += 1
        self.message_count += 1
        if self.start_ns is None:
            self.start_ns = self.end_ns = log_time
        elif log_time < self.start_ns:
            self.start_ns = log_time
        elif log_time > self.end_ns:
            self.end_ns = log_time
        if self.flush_period > 0 and self.message_count % _FLUSH_CHECK_EVERY == 0:
            self.maybe_flush()

    def maybe_flush(self) -> None:
        """Close the current chunk if ``flush_period`` has passed since the last one."""
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._writer.flush()
            self._last_flush = now

    def metadata(self) -> dict[str, Any]:
        """``start`` (first log time) and ``duration`` (last - first) so far, ns."""
        start = self.start_ns or 0
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        return {"start": start, "duration": duration}

    def metadata_yaml(self, top_level: bool = True) -> str:
        """metadata.yaml text of what is written so far (:func:`format_metadata`)."""
        m = self.metadata()
        custom = dict(self.custom_data)
        custom.setdefault("mcap_chunk_compression", self.compression)
        return format_metadata(self.topics, message_count=self.message_count, start_ns=m["start"],
                               duration_ns=m["duration"], file_name=self.file_name, custom_data=custom,
                               top_level=top_level)

    def close(self) -> None:
        """Finish the MCAP (last chunk, metadata record, summary, footer) and write
        ``metadata.yaml`` (atomically)."""
        if self.closed:
            return
        self.closed = True
        self._writer.add_metadata(METADATA_RECORD, {METADATA_RECORD_KEY: self.metadata_yaml(top_level=False)})
        self._writer.finish()
        self._sink.close()
        tmp = self.path / f"{METADATA_FILE}.tmp"
        tmp.write_text(self.metadata_yaml())
        os.replace(tmp, self.path / METADATA_FILE)

    def discard(self) -> None:
        """Close the file unfinished and remove the bag directory this writer made (a bag
        that must not be kept, e.g. an interrupted recovery); nothing is left."""
        if self.closed:
            return
        self.closed = True
        self._sink.close()
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
