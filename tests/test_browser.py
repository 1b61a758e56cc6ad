"""The replay in a real browser: headless Chromium on the exported HTML and the live server.

Chromium is driven over the DevTools protocol (a websocket, through tornado, which
meshcat already needs): the test waits until the page says its scene is loaded,
reads the animation's state, pauses the replay at t = 0.5 s, takes a screenshot and
checks that it is not blank (pixel variance once the background's vertical gradient
is removed) and that the finger's skin colour is there. Every request the page makes
is logged: the HTML file must fetch nothing from the network.

Skipped only when Chromium is absent (``apt-get install chromium``); with CI=true a
missing Chromium fails. ``FATIMP_UPDATE_DOCS=1`` saves the screenshot to
docs/img/replay_finger.png.
"""

from __future__ import annotations

import asyncio
import base64
import colorsys
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from fatimp_nd.cli import main
from fatimp_nd.config import load
from fatimp_nd.replay import replay_run
from fatimp_nd.runner import run_experiment

REPO = Path(__file__).parents[1]
CHROMIUM = shutil.which("chromium")
WIDTH, HEIGHT = 1280, 720
#: residual pixel variance (grey levels in [0, 1]) above which a screenshot is "not blank";
#: the page with no scene measures < 1e-5, the finger at t = 0.5 s about 1.3e-2
VARIANCE_MIN = 2e-3
#: fraction of the pixels in the finger's skin colours (measured about 9 %)
SKIN_MIN = 0.01

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module", autouse=True)
def need_chromium():
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but chromium is not installed (.ci/run installs Debian's "
                        "'chromium'); the browser tests must run in CI")
        pytest.skip("headless Chromium not found (apt-get install chromium)")


@pytest.fixture(scope="module")
def finger_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("finger_run")
    run_experiment(load(REPO / "configs" / "finger_case1.toml"), out, plots=False)
    return out


class Chromium:
    """A headless Chromium with one page, driven over the DevTools protocol."""

    def __init__(self):
        self.profile = tempfile.mkdtemp(prefix="fatimp-chromium-")
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--enable-unsafe-swiftshader", "--remote-debugging-port=0",
             f"--user-data-dir={self.profile}", f"--window-size={WIDTH},{HEIGHT}",
             "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = Path(self.profile) / "DevToolsActivePort"
        t_end = time.monotonic() + 30
        while not (port_file.exists() and port_file.read_text().strip()):
            if time.monotonic() > t_end or self.proc.poll() is not None:
                self.close()
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.05)
        port = port_file.read_text().split()[0]
        tabs = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json").read())
        self.ws_url = next(t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page")
        self.requests: list[str] = []
        self.errors: list[str] = []

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:  # pragma: no cover
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self.profile, ignore_errors=True)

    async def session(self, url: str, script):
        """Open url, then run ``await script(call, evaluate)``; returns its result."""
        from tornado.websocket import websocket_connect

        ws = await websocket_connect(self.ws_url, max_message_size=1 << 28)
        counter = [0]

        async def call(method, **params):
            counter[0] += 1
            my = counter[0]
            await ws.write_message(json.dumps({"id": my, "method": method, "params": params}))
            while True:
                msg = json.loads(await asyncio.wait_for(ws.read_message(), 60))
                if msg.get("method") == "Network.requestWillBeSent":
                    self.requests.append(msg["params"]["request"]["url"])
                elif msg.get("method") == "Runtime.exceptionThrown":
                    self.errors.append(json.dumps(msg["params"])[:500])
                if msg.get("id") == my:
                    return msg

        async def evaluate(expr):
            r = await call("Runtime.evaluate", expression=expr, returnByValue=True,
                           awaitPromise=True)
            return r["result"]["result"].get("value")

        await call("Network.enable")
        await call("Runtime.enable")
        await call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT,
                   deviceScaleFactor=1, mobile=False)
        await call("Page.enable")
        await call("Page.navigate", url=url)
        try:
            return await script(call, evaluate)
        finally:
            ws.close()


async def wait_for(evaluate, expr: str, timeout: float = 30.0):
    t_end = time.monotonic() + timeout
    while True:
        v = await evaluate(expr)
        if v:
            return v
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out waiting for {expr}")
        await asyncio.sleep(0.1)


async def screenshot(call) -> np.ndarray:
    r = await call("Page.captureScreenshot", format="png")
    png = base64.b64decode(r["result"]["data"])
    return mpimg.imread(io.BytesIO(png), format="png")[:, :, :3], png


def not_blank(img: np.ndarray) -> float:
    """Pixel variance of the grey image once each row's median is removed."""
    grey = img.mean(axis=2)
    return float(np.var(grey - np.median(grey, axis=1, keepdims=True)))


#: The animator's clock against the page's own wall clock, both read inside the page (a
#: round trip of the DevTools protocol under load is not in the interval): samples of
#: [animator time, wall seconds] every 50 ms over 0.8 s. The animation loops (duration
#: 1 s), so one difference over the whole interval is ambiguous by whole loops when the
#: page is starved and the timer fires late (a 1.33 s interval read as 0.33 s: rate 0.25
#: under load); :func:`playback_rate` uses only consecutive samples less than half a loop
#: apart, whose difference modulo the duration is unambiguous.
PLAYBACK_JS = """new Promise(done => {
    const out = [[viewer.animator.time, performance.now() / 1000]];
    const id = setInterval(() => out.push([viewer.animator.time, performance.now() / 1000]), 50);
    setTimeout(() => { clearInterval(id); out.push([viewer.animator.time,
                                                    performance.now() / 1000]); done(out); }, 800);
})"""


def playback_rate(samples, duration: float) -> tuple[float, float]:
    """Simulated seconds per wall second from [animator time, wall s] samples of a looping
    animation, over the consecutive pairs less than duration / 2 apart in wall time; and
    the wall time those pairs cover [s]."""
    adv = wall = 0.0
    for (a0, w0), (a1, w1) in zip(samples, samples[1:], strict=False):
        if 0.0 < w1 - w0 < 0.5 * duration:
            adv += (a1 - a0) % duration
            wall += w1 - w0
    return (adv / wall if wall > 0.0 else float("nan")), wall


def skin_fraction(img: np.ndarray) -> float:
    """Fraction of pixels in the finger's colours (URDF skin_light / skin_dark, shaded)."""
    flat = img.reshape(-1, 3)
    hsv = np.array([colorsys.rgb_to_hsv(*p) for p in flat[:: 7]])  # every 7th pixel
    h, s, v = hsv[:, 0] * 360, hsv[:, 1], hsv[:, 2]
    # skin_light (0.96, 0.80, 0.69): hue 24 deg, saturation 0.28; skin_dark hue 24, 0.36
    return float(np.mean((h > 12) & (h < 36) & (s > 0.12) & (s < 0.55) & (v > 0.35)))


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_exported_html_in_chromium(finger_run, tmp_path):
    html = tmp_path / "finger.html"
    assert main(["replay", str(finger_run), "--html", str(html)]) == 0
    chrome = Chromium()

    async def script(call, evaluate):
        await wait_for(evaluate, "document.body.getAttribute('data-fatimp-ready') === '1'")
        n_actions = await evaluate("viewer.animator.actions.length")
        samples = await evaluate(PLAYBACK_JS)
        duration = await evaluate("viewer.animator.duration")
        rate, covered = playback_rate(samples, duration)  # simulated s per wall s (speed 1)
        assert covered > 0.3, samples  # enough of the interval in unambiguous pairs
        # pause at t = 0.5 s (the finger in contact, the arrow and the trace showing)
        await evaluate("viewer.animator.pause(); viewer.animator.seek(0.5); "
                       "viewer.animator.display_progress(0.5); true")
        await asyncio.sleep(0.5)
        clock = await evaluate("document.getElementById('clock').textContent")
        img, png = await screenshot(call)
        return n_actions, rate, duration, clock, img, png

    try:
        n_actions, rate, duration, clock, img, png = asyncio.run(
            chrome.session(html.resolve().as_uri(), script))
    finally:
        chrome.close()
    assert not chrome.errors, chrome.errors
    # the animation is loaded and playing in (virtual) real time
    assert n_actions >= 3 + 2 + 60  # robot visuals, surface, trace chunks (+ arrow parts)
    assert duration == pytest.approx(1.0, abs=1e-9)
    print(f"playback rate {rate:.3f} simulated s per s")
    assert 0.7 < rate < 1.3  # real time (the evaluations' latency blurs it a little)
    assert clock == "0.500"
    # offline: the page fetched nothing but itself (and its own data: / blob: URLs)
    remote = [u for u in chrome.requests if not u.startswith(("file:", "data:", "blob:"))]
    assert not remote, remote
    assert img.shape == (HEIGHT, WIDTH, 3)
    var = not_blank(img)
    skin = skin_fraction(img)
    print(f"screenshot: residual variance {var:.4g}, skin pixels {skin:.3%}")
    assert var > VARIANCE_MIN
    assert skin > SKIN_MIN
    if os.environ.get("FATIMP_UPDATE_DOCS") == "1":
        out = REPO / "docs" / "img" / "replay_finger.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(png)


@pytest.mark.slow  # a headless Chromium (2 s); the full suite (CI) runs it
def test_blank_page_fails_the_checks(tmp_path):
    """The thresholds separate a page without a scene from the replay."""
    page = tmp_path / "blank.html"
    page.write_text('<html><body style="margin:0;height:100vh;'
                    'background:linear-gradient(#fafafc,#c4cad6)"></body></html>')
    chrome = Chromium()

    async def script(call, evaluate):
        await asyncio.sleep(0.5)
        return await screenshot(call)

    try:
        img, _ = asyncio.run(chrome.session(page.resolve().as_uri(), script))
    finally:
        chrome.close()
    print(f"blank page: residual variance {not_blank(img):.4g}, "
          f"skin pixels {skin_fraction(img):.3%}")
    assert not_blank(img) < VARIANCE_MIN
    assert skin_fraction(img) < SKIN_MIN


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_live_replay_in_chromium(finger_run):
    scene = replay_run(finger_run, speed=0.5, hold=False, echo=lambda *a: None)
    srv = scene.server
    chrome = Chromium()

    async def script(call, evaluate):
        await wait_for(evaluate, "typeof viewer !== 'undefined' && "
                                 "viewer.animator.actions.length > 0")
        samples = await evaluate(PLAYBACK_JS)
        duration = await evaluate("viewer.animator.duration")
        n = await evaluate("viewer.animator.actions.length")
        # the legend and the clock of the HTML export, on the live page too
        legend = await evaluate("document.getElementById('legend').textContent")
        clocks = []
        for _ in range(2):
            clocks.append(await evaluate("document.getElementById('clock').textContent"))
            await asyncio.sleep(0.3)
        img, _ = await screenshot(call)
        rate, covered = playback_rate(samples, duration)
        assert covered > 0.3, samples  # enough of the interval in unambiguous pairs
        return rate, duration, n, img, legend, clocks

    try:
        rate, duration, n, img, legend, clocks = asyncio.run(chrome.session(srv.web_url,
                                                                             script))
    finally:
        chrome.close()
        srv.close()
    assert not chrome.errors, chrome.errors
    assert n >= 65  # the animation reached the browser ...
    assert duration == pytest.approx(2.0, abs=1e-9)  # 1 s of run at speed 0.5
    assert 0.7 < rate < 1.3  # ... and plays in real time (playback seconds per second)
    assert skin_fraction(img) > SKIN_MIN
    assert srv.web_url.endswith("/fatimp/")
    assert "finger_case1" in legend and "desired path" in legend and "k" in legend
    assert all(0.0 <= float(c) <= 1.0 for c in clocks) and clocks[0] != clocks[1]


def test_playback_rate_unwraps_only_short_pairs():
    """The rate estimate of the looping animation (duration 1 s): real time sampled every
    50 ms gives 1; a late timer (a 0.53 s gap, whose difference 0.53 would read as 0.53 or
    1.53) is left out rather than misread; a wrap inside a short pair is unwrapped."""
    d = 1.0
    w = [0.05 * k for k in range(17)]  # 0 .. 0.8 s
    samples = [[(0.9 + x) % d, x] for x in w]  # real time, wrapping at t = 0.1 s
    rate, covered = playback_rate(samples, d)
    assert rate == pytest.approx(1.0, rel=1e-12) and covered == pytest.approx(0.8)
    late = [[0.2, 0.0], [0.25, 0.05], [0.78, 0.58], [0.83, 0.63]]  # one 0.53 s gap
    rate, covered = playback_rate(late, d)
    assert rate == pytest.approx(1.0, rel=1e-12) and covered == pytest.approx(0.1)
    half = [[0.0, 0.0], [0.5, 0.25]]  # a pair at twice real time, still unambiguous
    assert playback_rate(half, d)[0] == pytest.approx(2.0)
