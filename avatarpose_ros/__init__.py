"""Thin ROS 2 layer over avatarpose_core: the refiner node, its synchronisation, windowing and transports."""
