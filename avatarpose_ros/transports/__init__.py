"""How messages reach the pipeline: `bag` (rosbag2 in, MCAP out), `dds` (plain DDS in the ROS 2 wire
format, through `dds_node` and `dds_wire`) and `rclpy_node` (a real ROS 2 node; imported only with rclpy)."""
