"""BagReader.header_stamps: the header stamps read from the CDR bytes equal the decoded ones, in both
storages, whatever the log times."""

import pytest

from avatarpose_core.rosmsg import BagError, BagReader, BagWriter

from rosmsg_samples import image_msg, keypoints_msg


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_header_stamps_match_the_decoded_headers(store, tmp_path, storage):
    with BagWriter(tmp_path / "bag", storage=storage, typestore=store) as bag:
        bag.add_topic("/cam0/image_raw", "sensor_msgs/msg/Image", qos="sensor_data")
        bag.add_topic("/cam0/keypoints", "avatarpose_msgs/msg/PersonKeypoints2DArray", qos="reliable")
        for i in range(4):
            stamp = 5 * 10**9 + i * 33_333_333 + 7          # header stamp: seconds and nanoseconds
            bag.write("/cam0/image_raw", 10**9 + i, image_msg(store, stamp, value=i))  # log time != header
            bag.write("/cam0/keypoints", 10**9 + i, keypoints_msg(store, stamp + 1))
    with BagReader(tmp_path / "bag") as bag:
        topics = ["/cam0/image_raw", "/cam0/keypoints"]
        decoded = [(t, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) for t, _, _, m in bag.messages(topics)]
        assert list(bag.header_stamps(topics)) == decoded
        assert decoded[1] == ("/cam0/keypoints", 5 * 10**9 + 8)
        with pytest.raises(BagError, match="no topic /cam9/keypoints"):
            list(bag.header_stamps(["/cam9/keypoints"]))
