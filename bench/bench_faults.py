"""Single-point corruption of BLF and MCAP logs: what fraction of the frames (messages) is kept.

For each log, N corruptions at random places (one flipped byte, or 16 zeroed bytes); the table
gives the kept fraction of all frames and of the *intact* ones — the frames outside the one
container (BLF) or chunk (MCAP) the corruption hit, which no reader can vouch for (its
compressed data is damaged). Target: at least 90 % of the intact frames kept.

    .venv/bin/python bench/bench_faults.py [--n 40]
"""
from __future__ import annotations

import argparse
import struct
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def blf_containers(raw: bytes):
    pos, out = struct.unpack_from("<L", raw, 4)[0], []
    while pos < len(raw):
        _, _, _, size, _ = struct.unpack_from("<4sHHLL", raw, pos)
        out.append((pos, pos + size))
        pos += size + size % 4
    return out


def count(path: Path) -> int:
    from rigreplay.decoders.can_frames import read_frames
    from rigreplay.decoders.mcap_log import read_mcap

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if path.suffix == ".mcap":
                log = read_mcap(path)
                return sum(f.height for f in log.topics.values())
            return read_frames(path).height
        except Exception:
            return 0


def mcap_chunks(path: Path):
    """(start byte, end byte) of each chunk, from the file's own chunk index."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return [(ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length) for ci in s.chunk_indexes]


def trial(path: Path, n: int, rng) -> dict:
    raw = path.read_bytes()
    total = count(path)
    blocks = blf_containers(raw) if path.suffix == ".blf" else mcap_chunks(path)
    kept, kept_intact = [], []
    with tempfile.TemporaryDirectory() as d:
        bad = Path(d) / path.name
        for k in range(n):
            b = bytearray(raw)
            at = int(rng.integers(len(raw) // 100, len(raw)))
            if k % 2:
                b[at] ^= 0xFF
            else:
                b[at:at + 16] = bytes(16)
            bad.write_bytes(bytes(b))
            got = count(bad)
            hit = next(((a, z) for a, z in blocks if a <= at < z), None)
            share = (hit[1] - hit[0]) / sum(z - a for a, z in blocks) if hit else 0.0  # frames in the hit block
            intact = total * (1 - share)
            kept.append(got / total)
            kept_intact.append(min(1.0, got / intact) if intact else 1.0)
    return {"kept": np.array(kept), "intact": np.array(kept_intact), "blocks": len(blocks), "total": total}


def long_logs(folder: Path) -> list[Path]:
    from rigreplay.replay.cli import main

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for suffix in (".blf", ".mcap"):
        log = folder / f"long_60s{suffix}"
        if not log.exists():
            args = ["simulate", "--tire", str(ROOT / "sample_logs/tires/tire2.toml"), "--rig",
                    str(ROOT / "sample_logs/rig.toml"), "-o", str(log), "--seed", "9"]
            for v0 in (10, 8, 12, 9, 11, 10, 8, 12, 9, 11):
                args += ["--v0-mps", str(v0)]
            assert main(args) == 0
        out.append(log)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    logs = [ROOT / "sample_logs/tire2_v10.blf", ROOT / "sample_logs/tire2_v10.mcap"] + long_logs(ROOT / "out/faults")
    print(f"{'log':24s} {'frames':>7s} {'blocks':>6s}  kept of all: min / median / mean   kept of intact: min / median / mean")
    ok = True
    for log in logs:
        r = trial(log, args.n, rng)
        k, i = r["kept"], r["intact"]
        print(f"{log.name:24s} {r['total']:7d} {r['blocks']:6d}  {k.min():6.1%} / {np.median(k):6.1%} / {k.mean():6.1%}"
              f"          {i.min():6.1%} / {np.median(i):6.1%} / {i.mean():6.1%}")
        ok &= bool(np.mean(i >= 0.9) >= 0.9)
    print(f"target (>= 90 % of the intact frames kept in >= 90 % of the corruptions): {'met' if ok else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
