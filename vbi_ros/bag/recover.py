"""Rescuing the readable part of a damaged MCAP file (``vbi-bag recover``)."""
from __future__ import annotations

from pathlib import Path

from .definitions import TYPE_HASH_METADATA_KEY
from .errors import BagError
from .reader import scan_file, topic_info
from .writer import DEFAULT_CHUNK_SIZE, BagWriter

__all__ = ["recover_bag"]


def recover_bag(broken: Path | str, out_dir: Path | str, compression: str = "zstd",
                chunk_size: int = DEFAULT_CHUNK_SIZE) -> tuple[BagWriter, str]:
    """Rewrite every complete message of a damaged MCAP file into a new bag directory.

    ``broken`` is the ``.mcap`` file (or a directory: its first ``*.mcap``), e.g. of a
    SIGKILLed writer; ``out_dir`` must not exist.  Every record up to the first damage is
    kept: schemas and channels with their QoS (none if its text is damaged) and type hash,
    messages in log-time order
    (``metadata.yaml`` ``custom_data`` says ``recovered_from``).  Returns (closed writer,
    the damage found, "" if the file was intact).  Raises :class:`BagError` if nothing can
    be rescued (no MCAP header).  Interrupted (KeyboardInterrupt) or failed while writing,
    it removes ``out_dir`` before re-raising: a recovery is kept only complete.
    """
    broken = Path(broken)
    if broken.is_dir():
        files = sorted(broken.glob("*.mcap"))
        if not files:
            raise BagError(broken, "directory holds no .mcap file")
        broken = files[0]
    if not broken.exists():
        raise BagError(broken, "no such file or directory")
    scan = scan_file(broken, collect=True)
    if scan.header is None and scan.error:
        raise BagError(broken, scan.error)
    writer = BagWriter(out_dir, compression=compression, chunk_size=chunk_size, flush_period=0.0,
                       custom_data={"recovered_from": broken.name})
    try:
        cids: dict[int, int] = {}
        for cid, ch in scan.channels.items():
            schema = scan.schemas.get(ch.schema_id)
            if schema is None:
                continue
            try:
                qos = topic_info(ch, schema).offered_qos_profiles
            except ValueError:      # damaged QoS text: the messages matter more
                qos = []
            cids[cid] = writer.add_topic(
                ch.topic, schema.name, qos, type_description_hash=ch.metadata.get(TYPE_HASH_METADATA_KEY, ""),
                definition=schema.data.decode(errors="replace"), schema_encoding=schema.encoding or "ros2msg")
        for m in sorted(scan.messages, key=lambda m: m.log_time):
            if m.channel_id in cids:
                writer.write(cids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        writer.close()
    except BaseException:       # interrupted or failed (e.g. disk full): no partial copy
        writer.discard()
        raise
    return writer, scan.error
