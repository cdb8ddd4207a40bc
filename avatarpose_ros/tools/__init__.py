"""Command-line tools around the DDS transport: `play_bag` (like `ros2 bag play`) and `listen`."""
