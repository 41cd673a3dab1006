"""Shared helpers for the benchmarks: timing and the ratio line every benchmark prints."""
from __future__ import annotations

import time


def best_of(fn, *, repeat: int = 3):
    """(best wall time [s], last result) of ``repeat`` calls."""
    best, result = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def report(name: str, ours_s: float, baseline_s: float, target: float) -> None:
    ratio = baseline_s / ours_s
    verdict = "meets" if ratio >= target else "MISSES"
    print(f"{name}: ours {ours_s * 1e3:.2f} ms, baseline {baseline_s * 1e3:.2f} ms, "
          f"ratio {ratio:.1f}x ({verdict} the {target:g}x target)")


def option_values(settings: list[str]) -> dict:
    """``OPTION=VALUE`` strings (a bench's ``--set``) as keyword arguments: each value a Python
    literal where it is one (3, 0.005, True, (1,)), else the text itself."""
    import ast

    def value(text: str):
        try:
            return ast.literal_eval(text)
        except (ValueError, SyntaxError):
            return text

    return {k: value(v) for k, v in (x.split("=", 1) for x in settings)}
