"""Screenshots of the native Rerun viewer under Xvfb (``rerun FILE --screenshot-to PNG``: the
viewer drawn by its offscreen harness, 800 x 500 points at 2x in a 1600 x 1000 screen), and how
much of a box of one is drawn on. The tools come from ``make test-deps`` (Xvfb, Mesa's software
Vulkan driver: with GL alone the viewer refuses to start); a test skips, saying why, where they
cannot be had."""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

APT_PACKAGES = ("xvfb", "mesa-vulkan-drivers")



def rgb(png) -> np.ndarray:
    """A screenshot's pixels (height, width, 3) as ints, the file closed again."""
    with Image.open(png) as im:
        return np.asarray(im.convert("RGB"), dtype=int)


def size(png) -> tuple[int, int]:
    """A screenshot's (width, height), the file closed again."""
    with Image.open(png) as im:
        return im.size

def _has_vulkan_driver() -> bool:
    return any(Path(d).glob("*.json") for d in ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d") if Path(d).is_dir())


def xvfb_run() -> str:
    """``xvfb-run``, installed with apt-get (as root) when it or the Vulkan driver is missing."""
    exe = shutil.which("xvfb-run")
    if exe and _has_vulkan_driver():
        return exe
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip("no xvfb-run / Vulkan driver, and apt-get cannot install them here (not root): make test-deps")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    install = ["apt-get", "install", "-y", "-qq", "--no-install-recommends", *APT_PACKAGES]
    for cmd in (["apt-get", "update", "-qq"], install):
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        if r.returncode != 0:
            pytest.skip(f"apt-get could not install {' '.join(APT_PACKAGES)}: {r.stderr.strip()[-300:]}")
    return shutil.which("xvfb-run") or pytest.skip("xvfb installed but xvfb-run is not on PATH")


def screenshot(rrd: Path, png: Path, *, screen: str = "1600x1000", window: str | None = None,
               timeout_s: float = 240) -> None:
    """The viewer's first picture of ``rrd`` as it opens, in a fresh viewer state (a saved
    blueprint of an earlier run would replace the default layout) and without log notifications
    (a toast over the views)."""
    rerun = str(Path(sys.executable).with_name("rerun"))
    with socket.socket() as sock:  # the viewer also serves gRPC: a port of its own, next to other runs
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with tempfile.TemporaryDirectory(prefix="rigreplay-viewer-") as home:
        env = {**os.environ, "HOME": home, "XDG_DATA_HOME": f"{home}/data", "XDG_CONFIG_HOME": f"{home}/config",
               "XDG_CACHE_HOME": f"{home}/cache", "RUST_LOG": "error"}
        xvfb = [xvfb_run(), "-a", "-n", str(100 + port % 4000), "-s", f"-screen 0 {screen}x24"]  # apart, too
        size = ["--window-size", window] if window else []  # points (the default: 800 x 500)
        r = subprocess.run([*xvfb, rerun, str(rrd), "--port", str(port), "--screenshot-to", str(png), *size],
                           capture_output=True, text=True, env=env, timeout=timeout_s)
    if "lacking some abilities" in r.stderr or "No suitable graphics adapter" in r.stderr:
        pytest.skip(f"the viewer finds no usable graphics adapter here: {r.stderr.strip()[-300:]}")
    assert r.returncode == 0 and png.is_file(), r.stderr[-2000:]


def content(png: Path, box) -> float:
    """The fraction of pixels in ``box`` (x0, y0, x1, y1) that differ clearly from the box's most
    common colour (its background)."""
    im = rgb(png)
    x0, y0, x1, y1 = box
    a = im[y0:y1, x0:x1].reshape(-1, 3)
    # the colours as one number each (r, g, b in order: the same order, and the same first most
    # common colour, as np.unique's rows with axis=0, at a fraction of its cost)
    values, counts = np.unique((a[:, 0] << 16) | (a[:, 1] << 8) | a[:, 2], return_counts=True)
    top = int(values[np.argmax(counts)])
    background = np.array([top >> 16, (top >> 8) & 255, top & 255])
    return float(np.mean(np.abs(a - background).sum(axis=1) > 60))


def share_of(png: Path, box, colour, *, within: int = 60) -> float:
    """The fraction of pixels in ``box`` within ``within`` (sum of |channel differences|) of ``colour``."""
    im = rgb(png)
    x0, y0, x1, y1 = box
    return float(np.mean(np.abs(im[y0:y1, x0:x1].reshape(-1, 3) - np.asarray(colour)).sum(axis=1) < within))
