"""Thin ROS 2 layer over avatarpose_core: the refiner node, its synchronisation, windowing and transports.

`pipeline.RefinerPipeline` is the refiner without any transport (sync.py, windowing.py, worker.py,
inputs.py, stages.py, outputs.py); `transports/` carries messages to and from it; `cli.py` is `refiner`.
"""
