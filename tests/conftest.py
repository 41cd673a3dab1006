from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
EXTERNAL = ROOT.parent / "shared" / "external"


@pytest.fixture(scope="session")
def tire1():
    from rigreplay.models import load_tire

    return load_tire(SAMPLES / "tires/tire1.toml")


@pytest.fixture(scope="session")
def tire2():
    from rigreplay.models import load_tire

    return load_tire(SAMPLES / "tires/tire2.toml")


@pytest.fixture(scope="session")
def rig():
    from rigreplay.models import load_rig

    return load_rig(SAMPLES / "rig.toml")


@pytest.fixture(scope="session")
def rigid_rig(rig):
    import dataclasses

    return dataclasses.replace(rig, suspension="rigid")


def external(sub: str) -> Path:
    path = EXTERNAL / sub
    if not path.exists():
        pytest.skip(f"../shared/external/{sub} is not present on this machine")
    return path


@pytest.fixture(scope="session")
def tire2_analysis():
    """The sample log tire2_v10.blf analyzed once for the whole session (shared by the tests
    that only read an analysis)."""
    import warnings

    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = open_recording(SAMPLES / "tire2_v10.blf")
    tire, rig = resolve_parameters(rec, None, None)
    return analyze(rec, tire, rig)
