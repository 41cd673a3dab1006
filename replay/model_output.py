"""What ``bifurcation --json`` and ``design --json`` print, as typed objects (written by
``serialise.dumps``, described by the result schema: replay/schema.py). Every value is the
model's (the tire and rig files'), none measured."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ModelVStar:
    """The model's v* and every sigma = 0 crossing [m/s] at one load (``bifurcation``), with v*'s sd
    and 95 % interval from a fitted tire file's covariance (None without one)."""
    tire: str
    rig: str
    model_states: int  # 3 (rigid suspension) or 5 (compliant)
    normal_load_n: float
    v_star_mps: float | None  # None: sigma < 0 over the whole range
    v_star_sd_from_parameters_mps: float | None
    v_star_ci95_from_parameters_mps: tuple[float, float] | None
    crossings_mps: tuple[float, ...]
    destabilizing: tuple[bool, ...]  # per crossing: sigma turns positive below it
    frequency_at_v_star_hz: float | None
    v_range_mps: tuple[float, float]  # the speeds searched
    unstable_at_v_max: bool  # sigma > 0 at the top of the range: unstable above it too


@dataclass(frozen=True)
class Sweep:
    """v* over a grid of swept parameters: the names, each axis' values, v* [m/s] (nested as the
    axes, None where there is no crossing) and each grid point's crossings [m/s]."""
    names: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    v_star_mps: list  # nested lists of float | None, one level per swept axis
    crossings_mps: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class ModelSweep:
    """``bifurcation --sweep``: the tire, rig, model and load, and the sweep."""
    tire: str
    rig: str
    model_states: int
    normal_load_n: float
    sweep: Sweep


@dataclass(frozen=True)
class DesignOutput:
    """``design``: every value of the parameter ``name`` in ``range`` that puts the model's v* at the
    target [m/s], and the span of v* met in the range (None: no v* at all)."""
    name: str
    target_v_star_mps: float
    values: tuple[float, ...]
    range: tuple[float, float]
    v_star_span_mps: tuple[float, float] | None
