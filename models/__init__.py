"""The seed paper's physics: LuGre friction, the ring on a rigid or compliant suspension,
the dyno drum, equilibria, growth rates, Hopf speeds, simulation and identification.

Models never import decoders or rerun.
"""
from .bifurcation import Crossings, Sweep, crossings, sweep
from .errors import ArgumentError, IdentificationError, ModelError, ParameterError, RigreplayError, SimulationError
from .params import Rig, SidewallTable, Tire, load_rig, load_tire
from .stability import GrowthRate, growth_rate, quasi_static_margin
from .system import KERNEL_PARAMETERS, Drive, pack, with_value

__all__ = [
    "KERNEL_PARAMETERS", "ArgumentError", "Crossings", "Drive", "GrowthRate", "IdentificationError", "ModelError", "ParameterError",
    "Rig", "RigreplayError", "SidewallTable", "SimulationError",
    "Sweep", "Tire", "crossings", "growth_rate", "load_rig", "load_tire", "pack",
    "quasi_static_margin", "sweep", "with_value",
]
