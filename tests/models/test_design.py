"""The design inverse against the sweep (the compiled route) and the reference crossings."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rigreplay.models import crossings, sweep, with_value
from rigreplay.models.design import solve
from rigreplay.models.errors import ArgumentError, ParameterError
from rigreplay.replay.cli import main

from ..conftest import SAMPLES


@pytest.mark.parametrize("name, target", [("kt_nm_per_rad", 2.0), ("kst_nm_per_rad", 0.45), ("mu_s", 1.0)])
def test_the_value_found_puts_v_star_at_the_target(tire1, rig, name, target):
    d = solve(tire1, rig, name, target)
    assert d.values, d
    for x in d.values:
        t, r = with_value(tire1, rig, name, x)
        assert crossings(t, r).v_star_mps == pytest.approx(target, abs=1e-6)
        # the compiled sweep brackets the target around it (an independent route)
        v = sweep(tire1, rig, {name: np.array([0.98 * x, 1.02 * x])}).v_star_mps
        assert min(v) - 1e-6 <= target <= max(v) + 1e-6


def test_no_value_in_the_range_says_so_with_the_span(tire1, rig):
    d = solve(tire1, rig, "kt_nm_per_rad", 50.0)
    assert d.values == () and d.v_star_span_mps[1] < 50.0


def test_bad_requests(tire1, rig):
    with pytest.raises(ParameterError, match="patch_length_m"):
        solve(tire1, rig, "patch_length_m", 2.0)
    with pytest.raises(ArgumentError):
        solve(tire1, rig, "kt_nm_per_rad", -1.0)
    with pytest.raises(ParameterError, match="must be > 0"):
        solve(tire1, rig, "kt_nm_per_rad", 2.0, lo=-5.0, hi=10.0)


def test_design_cli(capsys):
    rc = main(["design", "--tire", str(SAMPLES / "tires/tire1.toml"), "--rig", str(SAMPLES / "rig.toml"),
               "--target-v-star-mps", "2", "--vary", "kt_nm_per_rad", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0 and len(doc["values"]) == 1 and 10000 < doc["values"][0] < 30000
