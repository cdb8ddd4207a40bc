"""Rewriting MCAP files the way other recorders write them (a test helper for the bag readers' tests)."""
from __future__ import annotations

from pathlib import Path


def rechunk_zstd(mcap: Path) -> None:
    """Rewrite an MCAP file with zstd-compressed chunks of 1 MiB (what `ros2 bag record` with the zstd
    storage presets writes), records copied as they are."""
    import io

    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    reader = make_reader(io.BytesIO(mcap.read_bytes()))
    summary = reader.get_summary()
    with mcap.open("wb") as fh:
        writer = Writer(fh, compression=CompressionType.ZSTD, chunk_size=1024 * 1024)
        writer.start(profile=reader.get_header().profile, library="avatarpose tests")
        for schema in summary.schemas.values():
            writer.register_schema(schema.name, schema.encoding, schema.data)
        for channel in summary.channels.values():
            writer.register_channel(channel.topic, channel.message_encoding, channel.schema_id, channel.metadata)
        for _, channel, msg in reader.iter_messages(log_time_order=False):
            writer.add_message(channel.id, msg.log_time, msg.data, msg.publish_time, msg.sequence)
        writer.finish()
