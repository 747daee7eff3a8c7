"""A real headless browser for the report tests: Debian's chromium driven over the DevTools
protocol on a pipe (``--remote-debugging-pipe``: commands on fd 3, replies on fd 4, each a JSON
text ended by a NUL byte), with the standard library only (docs/choices.md, "Reports").

    with Chromium(tmp_path) as browser:
        page = browser.open(path_to_html)   # page.errors, page.info, page.screenshot (PNG bytes)
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: Flags that work here as root, headless, with no network and a fresh profile.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--remote-debugging-pipe")
#: What the page reports about itself once loaded.
PAGE_INFO = """(() => ({
  title: document.title,
  h2: Array.from(document.querySelectorAll('h2')).map(h => h.textContent),
  images: Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight]),
  svg_paths: document.querySelectorAll('svg path').length,
  table_rows: Array.from(document.querySelectorAll('table')).map(t => t.rows.length),
  links: Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href')),
  remote: Array.from(document.querySelectorAll('[src],[href]'))
          .map(e => e.getAttribute('src') || e.getAttribute('href')).filter(u => /^([a-z]+:)?\\/\\//i.test(u)),
  scripts: document.scripts.length,
  height: document.documentElement.scrollHeight,
  first: (e => e ? [e.className, e.textContent.slice(0, 300), getComputedStyle(e).backgroundColor] : null)(
    document.querySelector('p.sub') && document.querySelector('p.sub').nextElementSibling),
  bad_cells: Array.from(document.querySelectorAll('td.bad')).map(td => getComputedStyle(td).color),
  page_width: document.documentElement.scrollWidth,
  cut: Array.from(document.querySelectorAll('.wide, pre, figure, canvas'))
       .filter(e => e.getClientRects().length
               && (e.scrollWidth > e.clientWidth + 1 || e.getBoundingClientRect().right > window.innerWidth + 1))
       .map(e => e.tagName + ' ' + e.className + ': ' + (e.textContent || '').slice(0, 60)),
  cut_off: Array.from(document.querySelectorAll('.wide, pre, figure'))
           .filter(e => e.scrollWidth > e.clientWidth + 1).map(e => e.className || e.tagName),
}))()"""


def available() -> bool:
    return Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)


@dataclass
class Page:
    errors: list[str]
    info: dict
    screenshot: bytes
    #: What ``open(..., then=...)`` returned (None without it).
    then: object = None


class Chromium:
    def __init__(self, profile: Path, timeout: float = 30.0):
        self.timeout, self.events, self._id, self._buf = timeout, [], 0, b""
        profile.mkdir(parents=True, exist_ok=True)
        to_r, to_w = os.pipe()
        from_r, from_w = os.pipe()
        # above fd 4, so that moving the child's ends onto 3 and 4 never overwrites one of them
        to_r, from_w = (fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (to_r, from_w))

        def onto_3_and_4():
            os.dup2(to_r, 3)
            os.dup2(from_w, 4)

        self.log = (profile / "chromium.log").open("wb")
        self.proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}"], stdin=subprocess.DEVNULL,
                                     stdout=self.log, stderr=self.log, close_fds=False, preexec_fn=onto_3_and_4)
        for fd in (to_r, from_w):
            os.close(fd)
        self._w, self._r = to_w, from_r

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.send("Browser.close")
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._w, self._r):
            os.close(fd)
        self.log.close()

    # --- the protocol -------------------------------------------------------------------
    def _next(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError("chromium did not answer in time")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed its DevTools pipe (see chromium.log in its profile)")
            self._buf += chunk
        text, _, self._buf = self._buf.partition(b"\0")
        message = json.loads(text)
        if "method" in message:
            self.events.append(message)
        return message

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._w, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._next(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def wait_for(self, method: str, session: str) -> dict:
        deadline = time.monotonic() + self.timeout
        seen = 0
        while True:
            for e in self.events[seen:]:
                if e["method"] == method and e.get("sessionId") == session:
                    return e
            seen = len(self.events)
            self._next(deadline)

    # --- a page -------------------------------------------------------------------------
    def open(self, path: Path, width: int = 1280, then=None) -> Page:
        """Load ``path`` in a new tab; its console errors, uncaught exceptions and failed loads,
        what it reports about itself (PAGE_INFO) and a full-page screenshot.  ``then(evaluate,
        send)``, if given, drives the page before the screenshot (``evaluate(js)``: its value;
        ``send(method, params)``: a DevTools command on the tab, e.g. Input.dispatchMouseEvent);
        what it returns is ``Page.then``, and the errors it causes are in ``Page.errors``."""
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        s = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.send(f"{domain}.enable", session=s)
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": False}, s)
        first = len(self.events)
        self.send("Page.navigate", {"url": Path(path).resolve().as_uri()}, s)
        self.wait_for("Page.loadEventFired", s)
        info = self.send("Runtime.evaluate", {"expression": PAGE_INFO, "returnByValue": True}, s)["result"]["value"]
        done = None
        if then is not None:
            def evaluate(js: str):
                reply = self.send("Runtime.evaluate", {"expression": js, "returnByValue": True}, s)
                if "exceptionDetails" in reply:
                    raise RuntimeError(f"{js}: {reply['exceptionDetails']}")
                return reply["result"].get("value")

            done = then(evaluate, lambda method, params=None: self.send(method, params, s))
        height = self.send("Page.getLayoutMetrics", session=s)["cssContentSize"]["height"]
        shot = self.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                   "clip": {"x": 0, "y": 0, "width": width, "height": height,
                                                            "scale": 1}}, s)["data"]
        errors = [_error(e) for e in self.events[first:] if e.get("sessionId") == s and _error(e)]
        self.send("Target.closeTarget", {"targetId": target})
        return Page(errors, info, base64.b64decode(shot), done)


def _error(event: dict) -> str | None:
    """The text of an event that is an error on the page's console, else None."""
    p, method = event.get("params", {}), event["method"]
    if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
        return "console." + p["type"] + ": " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"])
    if method == "Runtime.exceptionThrown":
        d = p["exceptionDetails"]
        return "exception: " + (d.get("exception", {}).get("description") or d.get("text", ""))
    if method == "Log.entryAdded" and p["entry"]["level"] == "error":
        return f"{p['entry']['source']}: {p['entry']['text']} {p['entry'].get('url', '')}".strip()
    return None
