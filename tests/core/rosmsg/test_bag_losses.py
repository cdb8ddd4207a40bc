"""BagReader.losses: what a read lost, counted against what the bag recorded (rosbags skips a garbled chunk
without a word; a salvaged MCAP ends at its damage; a record may not decode)."""

import pytest
from mcap.reader import make_reader

from avatarpose_core.rosmsg import BagError, BagReader, BagWriter

from mcap_rewrite import rechunk_zstd
from rosmsg_samples import image_msg

IMAGES = 12


def image_bag(store, path):
    """12 images of 230 kB (values 0..11) on /cam0/image_raw: three chunks of about 1 MiB."""
    with BagWriter(path, typestore=store) as bag:
        for i in range(IMAGES):
            bag.write("/cam0/image_raw", i * 10**8, image_msg(store, i * 10**8, width=320, height=240, value=i))
    return path / f"{path.name}.mcap"


def chunk_offsets(mcap):
    with mcap.open("rb") as fh:
        return [c.chunk_start_offset for c in make_reader(fh).get_summary().chunk_indexes]


def overwrite(mcap, offset, data):
    with mcap.open("r+b") as fh:
        fh.seek(offset)
        fh.write(data)


def test_a_sound_bag_loses_nothing(store, tmp_path):
    image_bag(store, tmp_path / "bag")
    with BagReader(tmp_path / "bag") as bag:
        assert len(list(bag.messages())) == IMAGES
        assert bag.damage is None and bag.losses.total == 0 and bag.losses.describe() == []


def test_a_garbled_chunk_that_rosbags_skips_is_counted_as_lost(store, tmp_path):
    mcap = image_bag(store, tmp_path / "bag")
    overwrite(mcap, chunk_offsets(mcap)[1] + 9, bytes(64))  # the second chunk's record lengths
    with BagReader(tmp_path / "bag") as bag:
        values = [int(m.msg.data[0]) for m in bag.messages()]
        lost = IMAGES - len(values)
        assert 0 < lost < IMAGES and values == sorted(values)
        assert bag.losses.by_topic == {"/cam0/image_raw": lost}
        assert bag.losses.describe() == [f"/cam0/image_raw: {lost} of {IMAGES} messages unreadable (damaged storage)"]
        assert "could not be read" in bag.damage
        list(bag.messages())  # a second pass does not count the same loss twice
        assert bag.losses.total == lost


def test_an_undecodable_message_is_skipped_and_counted_or_raised(store, tmp_path):
    mcap = image_bag(store, tmp_path / "bag")
    overwrite(mcap, chunk_offsets(mcap)[1] + 80, bytes(64))  # inside the first message of chunk two
    with BagReader(tmp_path / "bag") as bag:
        with pytest.raises(BagError, match="/cam0/image_raw at .* ns: cannot decode sensor_msgs/msg/Image"):
            list(bag.messages())
        assert len(list(bag.messages(skip_undecodable=True))) == IMAGES - 1
        assert bag.losses.undecodable == {"/cam0/image_raw": 1}
        assert "1 of 12 messages undecodable (first at" in bag.losses.describe()[0]


def test_a_truncated_bag_counts_what_metadata_recorded_beyond_the_cut(store, tmp_path):
    mcap = image_bag(store, tmp_path / "bag")
    with mcap.open("r+b") as fh:
        fh.truncate(int(mcap.stat().st_size * 0.7))
    with BagReader(tmp_path / "bag") as bag:
        kept = len(list(bag.messages()))
        assert 4 <= kept < IMAGES and "truncated" in bag.damage
        assert bag.losses.by_topic == {"/cam0/image_raw": IMAGES - kept}
    (tmp_path / "bag" / "metadata.yaml").unlink()  # without metadata nothing says how much was recorded
    with BagReader(tmp_path / "bag") as bag:
        assert len(list(bag.messages())) == kept and bag.losses.total == 0 and bag.damage


def test_past_a_chunk_that_does_not_decompress_the_rest_is_still_read(store, tmp_path):
    mcap = image_bag(store, tmp_path / "bag")
    rechunk_zstd(mcap)
    with mcap.open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) >= 3 and {c.compression for c in chunks} == {"zstd"}
    middle = chunks[1]
    overwrite(mcap, middle.chunk_start_offset + middle.chunk_length - 40, b"\xff" * 16)  # its compressed bytes
    with BagReader(tmp_path / "bag") as bag:
        values = [int(m.msg.data[0]) for m in bag.messages()]
        lost = IMAGES - len(values)
        assert 0 < lost < IMAGES - 2 and values[-1] == IMAGES - 1  # only the broken chunk's images are gone
        assert values == sorted(set(values)) and bag.losses.by_topic == {"/cam0/image_raw": lost}
        assert "could not be read" in bag.damage
