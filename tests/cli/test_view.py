"""velgain view: the page in headless Chromium (Playwright), its lifecycle, its refusals."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

VELGAIN = [sys.executable, "-m", "velgain_cli"]
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
MODEL = "triple_pendulum_initial"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def start(*args: str, cwd: Path) -> tuple[subprocess.Popen, str]:
    """``velgain view ...`` on a free port; returns the process and its URL once serving."""
    port = free_port()
    p = subprocess.Popen([*VELGAIN, "view", *args, "--port", str(port)], cwd=cwd,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None
    line = p.stdout.readline()  # blocks until the server is up (or the process ends)
    assert "serving http://127.0.0.1:" in line, (line, p.stderr.read() if p.poll() is not None else "")
    return p, f"http://127.0.0.1:{port}"


def stop(p: subprocess.Popen, sig: int = signal.SIGINT) -> int:
    p.send_signal(sig)
    return p.wait(timeout=30)


def gains_json(*q: str) -> dict:
    out = subprocess.run([*VELGAIN, "gains", MODEL, "-f", "json", *q], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


def printed(x: object) -> str:
    return "undefined" if x is None else f"{float(x) + 0.0:.6g}"  # type: ignore[arg-type]


def page_gains(page) -> dict:  # type: ignore[no-untyped-def]
    return page.evaluate("""() => Object.fromEntries([...document.querySelectorAll(
        '#vg-gains td[data-gain]')].map(td => [td.dataset.joint + '/' + td.dataset.gain,
        td.textContent]))""")


def page_q(page) -> dict:  # type: ignore[no-untyped-def]
    return page.evaluate("""() => Object.fromEntries([...document.querySelectorAll(
        '#vg-pose td[data-q]')].map(td => [td.dataset.q, td.dataset.value]))""")


def pose_title(page) -> str:  # type: ignore[no-untyped-def]
    return page.evaluate("() => document.querySelector('#vg-pose div').textContent")


def cell_on_screen(geo: dict, cell: tuple[int, int], shape: tuple[int, int],
                   box: list) -> tuple[float, float]:
    """Page pixel of a map cell's centre: the panel (centre, right, up, width, height; x right,
    y up) seen by a pinhole camera at position looking at look_at with the given up and
    vertical field of view, the canvas at box = (x, y, width, height)."""
    (i, j), (nx, ny) = cell, shape
    p = (np.asarray(geo["centre"]) + ((i + 0.5) / nx - 0.5) * geo["width"] * np.asarray(geo["right"])
         + ((j + 0.5) / ny - 0.5) * geo["height"] * np.asarray(geo["up"]))
    cam = geo["camera"]
    eye = np.asarray(cam["position"])
    fwd = np.asarray(cam["look_at"]) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, cam["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    v = p - eye
    depth = float(v @ fwd)
    t = np.tan(cam["fov"] / 2)
    bx, by, w, h = box
    ndc_x = float(v @ right) / depth / (t * w / h)
    ndc_y = float(v @ up) / depth / t
    return bx + (ndc_x + 1) / 2 * w, by + (1 - ndc_y) / 2 * h


def click_cell(page, want: tuple[int, int], shape: tuple[int, int]) -> tuple[str, dict]:  # type: ignore[no-untyped-def]
    """Click the centre of map cell ``want``, projected to the screen from the panel's place and
    the first view's camera (the page's #vg-map data; a pinhole camera, vertical fov); the pose
    panel's title and joint values once it answers."""
    geo = json.loads(page.evaluate("() => document.querySelector('#vg-map').dataset.geometry"))
    box = page.evaluate("""() => { const r = document.querySelector('canvas')
        .getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; }""")
    x, y = cell_on_screen(geo, want, shape, box)
    page.mouse.move(x, y)
    for _ in range(5):  # the same point again if the page was still busy
        page.mouse.click(x, y)
        page.wait_for_timeout(1000)
        if "map cell" in pose_title(page):
            break
    assert "map cell" in pose_title(page), "the click at the projected cell did not answer"
    page.wait_for_timeout(300)
    return pose_title(page), page_q(page)


def not_blank(page, path: Path) -> None:  # type: ignore[no-untyped-def]
    """The page's screenshot is not blank, nor its 3-D scene (left of the panel)."""
    from PIL import Image

    page.screenshot(path=str(path))
    pix = np.asarray(Image.open(path).convert("L"), float)
    assert pix.std() > 5.0
    canvas = np.asarray(Image.open(path).convert("RGB"), float)[:, :900]
    assert canvas.std(axis=(0, 1)).max() > 5.0  # the 3-D scene drew something


@contextlib.contextmanager
def map_page(tmp_path: Path, model: str, x: str, y: str, name: str):  # type: ignore[no-untyped-def]
    """``velgain map MODEL --x X --y Y -o NAME``, then ``velgain view MODEL --map NAME`` served
    and opened in Debian's chromium (never skipped: make test installs it first, make
    chromium): yields the page; the server is stopped by SIGINT afterwards and must exit 130."""
    from playwright.sync_api import sync_playwright

    assert os.access(CHROMIUM, os.X_OK), f"the browser test needs {CHROMIUM}: make chromium"
    subprocess.run([*VELGAIN, "map", model, "--x", x, "--y", y, "-o", name], cwd=tmp_path,
                   check=True, capture_output=True)
    proc, url = start(model, "--map", name, cwd=tmp_path)
    profile = tempfile.mkdtemp(dir=tmp_path)
    try:
        with sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, args=ARGS, headless=True,
                viewport={"width": 1400, "height": 850})
            page = ctx.new_page()
            page.goto(url)
            yield page
            ctx.close()
    finally:
        rc = stop(proc)
        shutil.rmtree(profile, ignore_errors=True)
    assert rc == 130


@pytest.mark.slow
def test_page_slider_gains_map_click_screenshot(tmp_path: Path) -> None:
    with map_page(tmp_path, MODEL, "q2=-0.6:0.6:6", "q3=-0.6:0.6:5", "m.h5") as page:
        page.wait_for_selector("#vg-gains td[data-gain]", state="attached", timeout=30000)
        # every gain at the start pose as velgain gains prints it
        start_rec = gains_json()
        shown = page_gains(page)
        for name, g in start_rec["gains"].items():
            assert shown[f"{name}/G_omega"] == printed(g["G_omega"])
        # move q2's slider: type 20 steps (2 pi / 400 each) into its number box (arrow keys
        # would also move viser's camera, which the map click below projects with)
        box_q2 = page.locator("[role=slider]").first.locator(
            "xpath=ancestor::*[.//input[not(@type='hidden')]][1]").locator(
            "input:not([type=hidden])").first
        box_q2.fill(f"{20 * 2 * np.pi / 400:.6f}")
        box_q2.press("Tab")
        page.wait_for_function("""() => { const td = document.querySelector(
            '#vg-pose td[data-q="q2"]'); return td && parseFloat(td.dataset.value) > 0.2; }""",
            timeout=20000)
        page.wait_for_timeout(500)  # the last key's update
        q = page_q(page)
        assert 0.2 < float(q["q2"]) < 0.5 and float(q["q3"]) == 0.0
        rec = gains_json("-q", f"q2={q['q2']}", "-q", f"q3={q['q3']}")
        shown = page_gains(page)
        for name, g in rec["gains"].items():
            for c in ("G_omega", "G_v", "G_m", "G_o"):
                assert shown[f"{name}/{c}"] == printed(g[c]), (name, c)
        # ranked by |G_omega|
        order = page.evaluate("""() => [...document.querySelectorAll(
            '#vg-gains td[data-gain="G_omega"]')].map(td => td.textContent)""")
        mags = [abs(float(x)) for x in order if x != "undefined"]
        assert mags == sorted(mags, reverse=True)
        not_blank(page, tmp_path / "page.png")
        want = (1, 3)
        title, q = click_cell(page, want, (6, 5))
        import h5py

        with h5py.File(tmp_path / "m.h5") as f:
            ax2, ax3 = f["axes/q2"][()], f["axes/q3"][()]
            G = f["gains/q2/G_omega"][()]
        i, j = (int(t) for t in title.split("(")[1].split(")")[0].split(","))
        assert (i, j) == want, title
        assert float(q["q2"]) == ax2[i] and float(q["q3"]) == ax3[j]
        shown = page_gains(page)
        assert shown["q2/G_omega"] == printed(G[i, j])
        rec = gains_json("-q", f"q2={q['q2']}", "-q", f"q3={q['q3']}")
        assert shown["q3/G_omega"] == printed(rec["gains"]["q3"]["G_omega"])


@pytest.mark.slow
def test_spatial_map_shows_g_min_and_a_click_poses_there(tmp_path: Path) -> None:
    """A spatial map written with default options (vector gains, G_min, G_min_omega) is
    loaded, its G_min (∞-norm) shown first, and a click on a cell poses the robot there with
    the file's G_min at that cell."""
    with map_page(tmp_path, "spatial_double_pendulum", "hx=-0.5:0.5:6", "hy=-0.5:0.5:5",
                  "s.h5") as page:
        page.wait_for_selector("#vg-map", state="attached", timeout=30000)
        page.wait_for_timeout(500)
        not_blank(page, tmp_path / "spatial.png")
        want = (4, 1)
        title, q = click_cell(page, want, (6, 5))
        import h5py

        with h5py.File(tmp_path / "s.h5") as f:
            hx, hy, G = f["axes/hx"][()], f["axes/hy"][()], f["G_min/inf"][()]
        i, j = (int(t) for t in title.split("(")[1].split(")")[0].split(","))
        assert (i, j) == want, title
        assert float(q["hx"]) == hx[i] and float(q["hy"]) == hy[j]
        assert f"map G_min/inf = {G[i, j]:.6g}" in title, title


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_and_releases_the_port(tmp_path: Path, sig: int, code: int) -> None:
    proc, url = start(MODEL, cwd=tmp_path)
    port = int(url.rsplit(":", 1)[1])
    assert not port_free(port)
    assert stop(proc, sig) == code
    assert proc.poll() == code  # the process is gone
    assert port_free(port)


@pytest.mark.slow
@pytest.mark.parametrize("args, what", [
    (["no_such_robot"], "no_such_robot"),
    ([MODEL, "-s", "missing.yaml"], "missing.yaml"),
    ([MODEL, "-q", "nope=1"], "nope"),
    ([MODEL, "--map", "missing.h5"], "missing.h5"),
])
def test_bad_input_exits_2_before_serving(tmp_path: Path, args: list, what: str) -> None:
    out = subprocess.run([*VELGAIN, "view", *args, "--port", str(free_port())], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "serving" not in out.stdout
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and what in lines[0] and "Traceback" not in out.stderr


@pytest.mark.slow
def test_port_in_use_is_one_line(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = subprocess.run([*VELGAIN, "view", MODEL, "--port", str(port)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{port}" in lines[0] and "in use" in lines[0]
