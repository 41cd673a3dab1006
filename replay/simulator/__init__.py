"""The project's rig simulator: the whole test's physics (``rigreplay.models.rigtest``),
sensors with noise, bias, quantisation, drift, jitter and dropped frames, and writers for
CAN logs (via cantools + python-can) and MCAP files (JSON, protobuf, raw CAN as ROS 2)."""
