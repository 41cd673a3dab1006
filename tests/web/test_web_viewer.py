"""The web viewer in a real browser: ``rigreplay view --serve-web`` serves a two-event log,
Debian's chromium (installed with apt-get when missing) opens it headless, puppeteer-core (npm,
``tests/web/package.json``) takes a screenshot over the DevTools protocol, clicks the second
event's tab and takes another; the plot areas must not be blank and the tab must switch."""
from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ..conftest import SAMPLES
from .native import content, rgb, size

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

HERE = Path(__file__).resolve().parent
NODE_HOME = Path.home() / ".cache" / "rigreplay-webtest"  # node_modules live here, not in the repo
W, H = 1600, 1000  # the page's size, CSS px
SCALE = 0.5  # device pixels per CSS px: the viewer draws (in software) a quarter of the pixels
TAB1_XY = (230, 50)  # the "event 1 · v* ..." tab of the default blueprint, CSS px from the top-left
# plot areas, CSS px (x0, y0, x1, y1), clear of the legends (whose text alone is content):
# ring speed, growth rate, sigma against speed
AREAS = {"ring": (30, 100, 880, 420), "sigma_t": (30, 580, 590, 690), "sigma_v": (620, 480, 1190, 690)}


def _chromium() -> str:
    exe = shutil.which("chromium")
    if exe:
        return exe
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip("no chromium, and apt-get cannot install it here (not root)")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"]):
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        if r.returncode != 0:
            pytest.skip(f"apt-get could not install chromium: {r.stderr.strip()[-300:]}")
    return shutil.which("chromium") or pytest.skip("chromium installed but not on PATH")


def _puppeteer() -> Path:
    if not shutil.which("node") or not shutil.which("npm"):
        pytest.skip("no node/npm to run puppeteer-core")
    NODE_HOME.mkdir(parents=True, exist_ok=True)
    want = (HERE / "package.json").read_text()
    if not (NODE_HOME / "node_modules" / "puppeteer-core").exists() or (NODE_HOME / "package.json").read_text() != want:
        (NODE_HOME / "package.json").write_text(want)
        r = subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--loglevel=error"], cwd=NODE_HOME,
                           capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            pytest.skip(f"npm could not install puppeteer-core: {r.stderr.strip()[-300:]}")
    shutil.copy(HERE / "screenshot.mjs", NODE_HOME / "screenshot.mjs")
    return NODE_HOME / "screenshot.mjs"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _judge(shooter, folder: Path, prefix: str, good, timeout_s: float = 140) -> None:
    """The verdict on each shot the script takes (``prefix<k>.png`` -> ``prefix<k>.verdict``): "yes"
    once ``good(shot)`` (the data have arrived, the tab has switched: slower on a loaded machine),
    or when the time is up, before the script's own 150 s (the assertions then say what is missing)."""
    deadline, k = time.monotonic() + timeout_s, 0
    while shooter.poll() is None:
        shot = folder / f"{prefix}{k}.png"
        if not shot.exists():
            time.sleep(0.05)
            continue
        yes = time.monotonic() > deadline or good(shot)
        # whole or not at all: the script reads a verdict as soon as the file exists (written in
        # place, it once read an empty "yes", took another shot that no one judged, and waited 150 s)
        part = folder / f"{prefix}{k}.verdict.part"
        part.write_text("yes" if yes else "no")
        os.replace(part, folder / f"{prefix}{k}.verdict")
        if yes:
            return
        k += 1


def _px(box):
    """A box in CSS px as the screenshot's pixels."""
    return tuple(int(round(c * SCALE)) for c in box)


def _drawn(shot: Path) -> bool:
    return all(content(shot, _px(box)) > 0.02 for box in AREAS.values())


def _ring_changed(a: Path, b: Path) -> float:
    """The fraction of the ring plot's pixels that differ between two shots."""
    x, y = rgb(a), rgb(b)
    x0, y0, x1, y1 = _px(AREAS["ring"])
    return float(np.mean(np.abs(x[y0:y1, x0:x1] - y[y0:y1, x0:x1]).sum(axis=2) > 60))


def test_web_viewer_shows_both_event_tabs(tmp_path):
    chromium = _chromium()
    script = _puppeteer()
    web, grpc = _free_port(), _free_port()
    view = subprocess.Popen([sys.executable, "-m", "rigreplay.replay.cli", "view", str(SAMPLES / "tire2_two_events.blf"),
                             "--serve-web", "--no-browser", "--web-port", str(web), "--grpc-port", str(grpc)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = view.stdout.readline()
            if not line:
                break
            if line.startswith("serving the web viewer: open "):
                url = line.split("open ", 1)[1].strip()
        assert url is not None and url.startswith("http://127.0.0.1:"), "view --serve-web printed no URL"
        shooter = subprocess.Popen(["node", str(script), chromium, url, str(tmp_path), str(W), str(H),
                                    *map(str, TAB1_XY), str(SCALE)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   cwd=NODE_HOME)
        _judge(shooter, tmp_path, "wait", _drawn)  # the accepted shot is the script's tab0.png
        _judge(shooter, tmp_path, "click",
               lambda shot: _drawn(shot) and _ring_changed(tmp_path / "tab0.png", shot) > 0.01)
        out, err = shooter.communicate(timeout=300)
        assert shooter.returncode == 0, err[-2000:]
        r = subprocess.CompletedProcess(shooter.args, shooter.returncode, out, err)
        print(json.loads(r.stdout.strip().splitlines()[-1]))  # what the script did, and when (ms)
        shots = [tmp_path / "tab0.png", tmp_path / "tab1.png"]
        for shot in shots:
            assert size(shot) == (round(W * SCALE), round(H * SCALE))
            for name, box in AREAS.items():
                assert content(shot, _px(box)) > 0.02, (f"{shot.name}: the {name} plot is blank "
                                                        f"({ {n: round(content(shot, _px(b)), 3) for n, b in AREAS.items()} })")
        assert _ring_changed(*shots) > 0.01, (f"clicking the second event's tab changed nothing "
                                              f"(clicked at {r.stdout.strip().splitlines()[-1]})")
    finally:
        os.killpg(view.pid, signal.SIGINT)
        try:
            view.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(view.pid, signal.SIGKILL)
        view.stdout.close()
