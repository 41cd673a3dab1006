"""Numbers as every table shows them: a fixed number of decimals per unit, so one column has one
precision (v* to 0.01 m/s, F_z to 1 N) whatever the value; differences signed. Unitless ratios
keep three significant figures."""
from __future__ import annotations

import math

DECIMALS = {"m/s": 2, "1/s": 2, "N": 0, "Hz": 1, "N m/rad": 0, "s": 3}
MINUS = "−"  # (U+2212: a minus, not a hyphen)


def fixed(v, unit: str, *, signed: bool = False) -> str:
    """``v`` in ``unit`` at that unit's decimals ("–" for none); ``signed``: a + on positives."""
    if v is None or not math.isfinite(v):
        return "–"
    if unit not in DECIMALS:
        text = "0" if v == 0 else f"{v:#.3g}".rstrip(".")
    else:
        text = f"{v:.{DECIMALS[unit]}f}"
        if float(text) == 0:
            text = text.lstrip("-")  # no "-0.00"
    if signed and not text.startswith("-") and float(text) != 0:
        text = "+" + text
    return text.replace("-", MINUS)
