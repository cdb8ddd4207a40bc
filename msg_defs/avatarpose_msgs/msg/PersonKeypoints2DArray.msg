# All people's 2D keypoints detected in one camera image.
#
# header.stamp: the stamp of the image the keypoints were detected in.
# header.frame_id: that camera's optical frame (e.g. "cam0_optical_frame": x right, y down, z forward).
std_msgs/Header header

# Name of the keypoint skeleton (joint order), e.g. "coco17", "coco23", "body25", "smpl24".
string skeleton

# Size in pixels of the image the coordinates refer to.
uint32 image_width
uint32 image_height

# One entry per detected person.
PersonKeypoints2D[] people
