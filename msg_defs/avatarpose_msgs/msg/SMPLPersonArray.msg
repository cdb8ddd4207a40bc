# All people estimated at one instant.
#
# header.stamp: the capture time of the frames the estimate was made from.
# header.frame_id: the world frame (right-handed, Z up, floor at z = 0) in which transl, global_orient
# and joints of every person are expressed.
std_msgs/Header header

# One entry per person; track_id identifies a person across messages.
SMPLPerson[] people
