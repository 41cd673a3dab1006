"""The seed paper's physics: LuGre friction, the ring on a rigid or compliant suspension,
the dyno drum, equilibria, growth rates, Hopf speeds, simulation and identification.

Models never import decoders or rerun. The names below load their module on first use
(PEP 562), so ``import rigreplay.models.errors`` — which every package does for the error
root — does not compile the kernels.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "bifurcation": ("Crossings", "Sweep", "crossings", "sweep"),
    "errors": ("ArgumentError", "IdentificationError", "ModelError", "ParameterError", "RigreplayError",
               "SimulationError"),
    "params": ("Rig", "SidewallTable", "Tire", "load_rig", "load_tire"),
    "stability": ("GrowthRate", "growth_rate", "quasi_static_margin"),
    "system": ("KERNEL_PARAMETERS", "Drive", "pack", "with_value"),
}
_WHERE = {name: mod for mod, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
