"""Package discovery for the one namespace (pyproject.toml holds everything else).

The top-level folders keep their short names (models/, decoders/, replay/) but install as
rigreplay.models, rigreplay.decoders, rigreplay.replay (pyproject's ``package-dir``).
setuptools' own discovery names packages after their folders, so every package below the three
roots is found here and given the prefix: a new subpackage needs no list to be edited
(tests/test_architecture.py checks the built wheel holds every folder with an __init__.py).
"""
from setuptools import find_packages, setup

ROOTS = ("models", "decoders", "replay")

setup(packages=[f"rigreplay.{p}" for p in find_packages(include=[*ROOTS, *(f"{r}.*" for r in ROOTS)])])
