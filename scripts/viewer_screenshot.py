"""Screenshot an evaluation recording in Rerun's web viewer, and measure the ego on it.

Usage (from the repository root)::

    PYTHONPATH=. .venv/bin/python scripts/viewer_screenshot.py \\
        data/runs/highway/taec/seed0/recordings/eval-it0010000-seed1000003.rrd \\
        --out docs/viewer_rerun.png

It (1) re-saves the recording with the current default blueprint and the BEV composite
(:func:`taec.recording.rerun.resave_rrd`; older files lack both), (2) serves it through
``rerun --serve-web`` on free ports (the command ``taec-recordings open --web --run``
runs), (3) loads the viewer in headless Chromium (Debian's ``chromium``;
WebGL through SwiftShader, no GPU), waits until the ego's green shows in the scene view,
saves a PNG, and (4) prints the ego box's size in pixels (its bounding box, found by the
ego's colour in the scene view, thin trail lines removed) and the scene view's size.

Chromium is driven over ``--remote-debugging-pipe`` with a few Chrome DevTools Protocol
commands: no Playwright or websocket package is needed, only the standard library and
Pillow (installed with matplotlib).
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from taec.recording.cli import start_viewer, stop_viewer, viewer_url
from taec.recording.rerun import resave_rrd


def free_port() -> int:
    """Returns a TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_http(url: str, timeout_s: float) -> None:
    """Return once ``url`` answers HTTP; raise ``TimeoutError`` after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            if time.monotonic() > end:
                raise TimeoutError(f"{url} did not answer in {timeout_s} s") from None
            time.sleep(0.2)


class Cdp:
    """A minimal Chrome DevTools Protocol client over Chromium's debugging pipe.

    Chromium reads commands from its fd 3 and writes replies and events to fd 4, each a
    JSON object ended by a NUL byte.
    """

    def __init__(self, chromium: str, args: list[str]) -> None:
        cmd_r, self._cmd_w = os.pipe()
        self._res_r, res_w = os.pipe()
        shell = f'exec "$0" "$@" 3<&{cmd_r} 4>&{res_w}'
        self.proc = subprocess.Popen(
            ["bash", "-c", shell, chromium, "--remote-debugging-pipe", *args],
            pass_fds=(cmd_r, res_w),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(cmd_r)
        os.close(res_w)
        self._buf = b""
        self._id = 0

    def call(self, method: str, session: str | None = None, **params: Any) -> dict[str, Any]:
        """Send one command; returns its result (events in between are skipped)."""
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return dict(reply.get("result", {}))

    def _read(self) -> dict[str, Any]:
        while b"\0" not in self._buf:
            data = os.read(self._res_r, 1 << 20)
            if not data:
                raise RuntimeError("chromium closed its debugging pipe")
            self._buf += data
        line, self._buf = self._buf.split(b"\0", 1)
        return dict(json.loads(line))

    def close(self) -> None:
        """Ask the browser to quit, then make sure it has."""
        try:
            self.call("Browser.close")
        except (RuntimeError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._cmd_w)
        os.close(self._res_r)


def ego_mask(rgb: np.ndarray) -> np.ndarray:
    """Returns a boolean mask of the pixels of ``rgb (H, W, 3)`` in the ego's green.

    Rerun draws the box translucent over the light background (a pale green fill, about
    (199, 227, 204)) with edges and the trail in ``EGO_RGBA`` itself: a pixel counts when
    its green exceeds both red and blue by 15 or more (``EGO_RGBA`` is (40, 200, 90)). No
    other scene colour is green.
    """
    r, g, b = (rgb[..., k].astype(np.int32) for k in range(3))
    return (g >= 120) & (g - np.maximum(r, b) >= 15)


def _erode(mask: np.ndarray, k: int) -> np.ndarray:
    """``mask`` eroded by a ``(2k+1)`` square (numpy shifts; scipy is not installed)."""
    out = mask.copy()
    padded = np.pad(mask, k)
    h, w = mask.shape
    for dy in range(2 * k + 1):
        for dx in range(2 * k + 1):
            out &= padded[dy : dy + h, dx : dx + w]
    return out


def largest_blob_bbox(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """Returns ``(x0, y0, width, height)`` of the largest 4-connected blob of ``mask``.

    Thin lines (the ego trail, the route) are first removed by an erosion by a 5x5
    square, and the blob's box is grown back by the same 2 px. A plain flood fill:
    the masks are small and scipy is not a dependency.
    """
    core = _erode(mask, 2)
    seen = np.zeros_like(core)
    best: list[tuple[int, int]] = []
    for y0, x0 in zip(*np.nonzero(core), strict=True):
        if seen[y0, x0]:
            continue
        stack, blob = [(int(y0), int(x0))], []
        seen[y0, x0] = True
        while stack:
            y, x = stack.pop()
            blob.append((y, x))
            for ny, nx in ((y + 1, x), (y - 1, x), (y, x + 1), (y, x - 1)):
                if 0 <= ny < core.shape[0] and 0 <= nx < core.shape[1]:
                    if core[ny, nx] and not seen[ny, nx]:
                        seen[ny, nx] = True
                        stack.append((ny, nx))
        if len(blob) > len(best):
            best = blob
    if not best:
        return None
    ys, xs = np.array(best).T
    return int(xs.min()) - 2, int(ys.min()) - 2, int(np.ptp(xs)) + 5, int(np.ptp(ys)) + 5


SEPARATOR_RGB = (223, 223, 223)
"""The colour of the lines between Rerun's panels (0.46, light theme)."""


def _lines(rgb: np.ndarray, axis: int) -> np.ndarray:
    """Indices of the rows (``axis=1``) or columns (``axis=0``) that are 90 % separator."""
    on = np.all(rgb == SEPARATOR_RGB, axis=-1)
    return np.flatnonzero(on.mean(axis=axis) > 0.9)


def scene_view(rgb: np.ndarray) -> tuple[int, int, int, int]:
    """Returns ``(x0, y0, x1, y1)`` of the scene view (title bar included) found by the
    separator lines around it: the first column line right of the middle (the scene has
    2/3 of the width), the top bar's line and the time panel's line."""
    h, w = rgb.shape[:2]
    cols = [x for x in _lines(rgb[h // 10 : -h // 10], 0) if x > w // 2]
    x1 = int(cols[0]) if cols else int(w * 2 / 3)
    rows = _lines(rgb[:, :x1], 1)
    top = [y for y in rows if y < h // 4]
    bottom = [y for y in rows if y > h * 3 // 4]
    y0 = int(top[0]) + 1 if top else 36
    y1 = int(bottom[-1]) if bottom else h - 30
    return 0, y0, x1, y1


TITLE_BAR_PX = 30
"""Height of a view's title bar (tab names), left out of the ego search."""


class Page:
    """One browser tab of :class:`Cdp`: load, screenshot, click."""

    def __init__(self, cdp: Cdp, size: tuple[int, int]) -> None:
        self.cdp = cdp
        target = cdp.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = cdp.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        w, h = size
        metrics = {"width": w, "height": h, "deviceScaleFactor": 1, "mobile": False}
        cdp.call("Emulation.setDeviceMetricsOverride", self.session, **metrics)

    def goto(self, url: str) -> None:
        """Start loading ``url``."""
        self.cdp.call("Page.navigate", self.session, url=url)

    def shot(self) -> np.ndarray:
        """Returns a screenshot as ``(H, W, 3)`` uint8 RGB."""
        png = self.cdp.call("Page.captureScreenshot", self.session, format="png")["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(png))).convert("RGB"))

    def click(self, x: float, y: float) -> None:
        """A left click at ``(x, y)`` CSS pixels."""
        for kind in ("mousePressed", "mouseReleased"):
            event = {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}
            self.cdp.call("Input.dispatchMouseEvent", self.session, **event)


PAUSE_BUTTON = (26, 15)
"""Rerun 0.46's play/pause button: x from the left, y from the bottom [px]."""


def time_bar(rgb: np.ndarray) -> tuple[int, int, int]:
    """Returns ``(x_first, x_last, y)`` of the time panel's bar of event ticks: the first
    and last dark pixels of the row of the pause button, right of the speed controls."""
    y = rgb.shape[0] - PAUSE_BUTTON[1]
    dark = np.flatnonzero(rgb[y, :, :].max(axis=1) < 120)
    dark = dark[(dark > rgb.shape[1] * 0.2) & (dark < rgb.shape[1] * 0.95)]
    return int(dark[0]), int(dark[-1]), y


def seek(page: Page, fraction: float, settle_s: float) -> np.ndarray:
    """Pause playback at ``fraction`` of the timeline; returns the screenshot there.

    The viewer starts playing as data arrives; a click on the bar moves the time there
    and a click on the pause button stops it (clicked again if it started it instead).
    """
    x0, x1, y = time_bar(page.shot())
    x = x0 + fraction * (x1 - x0)
    pause = (PAUSE_BUTTON[0], y)
    page.click(*pause)
    page.click(x, y)
    for _ in range(3):
        time.sleep(settle_s)
        before = page.shot()
        time.sleep(1.0)
        after = page.shot()
        if np.array_equal(before, after):
            return after
        page.click(*pause)  # it was paused: that click played it
        page.click(x, y)
    return after


def capture(
    url: str,
    size: tuple[int, int],
    wait_s: float,
    at: float | None = None,
    settle_s: float = 3.0,
) -> tuple[np.ndarray, float]:
    """Load ``url`` in headless Chromium; returns a screenshot as RGB, once the ego shows
    in the scene view (and ``settle_s`` more), or after ``wait_s``; and the seconds that
    took. With ``at``, paused at that fraction of the episode (0: its first step)."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise FileNotFoundError("chromium is not installed (apt-get install chromium)")
    args = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader"]
    args += ["--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
    args += [f"--window-size={size[0]},{size[1]}", "about:blank"]
    cdp = Cdp(chromium, args)
    start = time.monotonic()
    try:
        page = Page(cdp, size)
        page.goto(url)
        while True:
            time.sleep(2.0)
            rgb = page.shot()
            if find_ego(rgb) is not None:
                time.sleep(settle_s)  # the rest of the panels finish drawing
                rgb = page.shot() if at is None else seek(page, at, settle_s)
                return rgb, time.monotonic() - start
            if time.monotonic() - start > wait_s:
                return rgb, time.monotonic() - start
    finally:
        cdp.close()


def find_ego(rgb: np.ndarray) -> tuple[int, int, int, int] | None:
    """Returns the ego box ``(x, y, width, height)`` in screenshot pixels, or ``None``."""
    x0, y0, x1, y1 = scene_view(rgb)
    y0 += TITLE_BAR_PX
    box = largest_blob_bbox(ego_mask(rgb[y0:y1, x0:x1]))
    return None if box is None else (box[0] + x0, box[1] + y0, box[2], box[3])


def main(argv: list[str] | None = None) -> int:
    """Screenshot one recording; returns 0 when the ego was found on it."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("rrd", type=Path, help="an evaluation episode's .rrd")
    p.add_argument("--out", type=Path, default=Path("docs/viewer_rerun.png"))
    p.add_argument("--size", default="1600x1000", help="browser window, WIDTHxHEIGHT")
    p.add_argument("--wait", type=float, default=90.0, help="give up after [s]")
    p.add_argument(
        "--at", type=float, help="pause at this fraction of the episode (0: its first step)"
    )
    args = p.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    web, grpc = free_port(), free_port()
    with tempfile.TemporaryDirectory(prefix="taec-shot-") as tmp:
        rrd = Path(tmp) / "episode.rrd"
        resave_rrd(args.rrd, rrd)
        server = start_viewer([rrd], web, grpc, quiet=True)
        try:
            wait_http(f"http://127.0.0.1:{web}/", 30.0)
            rgb, took = capture(viewer_url(web, grpc), (size[0], size[1]), args.wait, args.at)
        finally:
            stop_viewer(server)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(rgb).save(args.out, optimize=True)
    x0, y0, x1, y1 = scene_view(rgb)
    box = find_ego(rgb)
    print(f"screenshot {args.out} ({rgb.shape[1]}x{rgb.shape[0]} px, {took:.0f} s)")
    print(f"scene view: {x1 - x0}x{y1 - y0} px at ({x0}, {y0}), title bar included")
    if box is None:
        print("ego NOT found in the scene view")
        return 1
    bx, by, bw, bh = box
    centre = (bx + bw / 2 - (x0 + x1) / 2, by + bh / 2 - (y0 + TITLE_BAR_PX + y1) / 2)
    print(f"ego box: {bw}x{bh} px at ({bx}, {by}), {centre[0]:+.0f}, {centre[1]:+.0f} px")
    print("  from the centre of the 3-D viewport")
    return 0


if __name__ == "__main__":
    sys.exit(main())
