"""Rig logs into polars frames: CAN logs (every format python-can reads) decoded with DBC
files, and MCAP files through mcap's decoder factories. Of the models, decoders import only
the error root (``rigreplay.models.errors``); never the physics, never replay or rerun."""
