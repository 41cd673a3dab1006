"""Rig logs into polars frames: CAN logs (every format python-can reads) decoded with DBC
files, and MCAP files through mcap's decoder factories. Decoders never import models."""
