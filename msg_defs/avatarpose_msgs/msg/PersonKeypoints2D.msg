# One person's 2D keypoints in one image.
#
# x, y and score have one entry per joint of the skeleton named by the enclosing
# PersonKeypoints2DArray, in that skeleton's order. x, y are pixel coordinates in the image, OpenCV
# convention (x right, y down, the centre of the top-left pixel at (0, 0)). A keypoint is missing where
# x or y is NaN or its score is 0.

# Identity of the person (a track or detection id), -1 if unknown.
int32 person_id -1

# Horizontal pixel coordinates, one per joint.
float32[] x

# Vertical pixel coordinates, one per joint.
float32[] y

# Detection confidence per joint in [0, 1]; 0 means missing.
float32[] score
