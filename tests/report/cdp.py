"""A minimal Chrome DevTools Protocol client over ``--remote-debugging-pipe``.

Chromium reads CDP commands from file descriptor 3 and writes responses and events to file
descriptor 4, each message a JSON text terminated by a NUL byte. That needs no websocket library
and no TCP port. Only what the report's browser test uses is here: send a command (optionally
to an attached page session), collect events, wait for one.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

CHROMIUM = Path("/usr/bin/chromium")

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--disable-default-apps",
    "--mute-audio",
    "--hide-scrollbars",
    "--remote-debugging-pipe",
)


def chromium_path() -> Path | None:
    """The system Chromium, or None when it is not installed."""
    if CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK):
        return CHROMIUM
    found = shutil.which("chromium")
    return Path(found) if found else None


class CdpError(RuntimeError):
    """A CDP command failed or the browser went away."""


class Browser:
    """A headless Chromium driven through the DevTools pipe."""

    def __init__(self, executable: Path, user_data_dir: Path, timeout: float = 60.0) -> None:
        self.timeout = timeout
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        # move the child's ends above 9 so the redirections below cannot clobber them, then
        # let bash put them on descriptors 3 and 4, where Chromium expects the pipe
        r_hi = fcntl.fcntl(to_child_r, fcntl.F_DUPFD, 20)
        w_hi = fcntl.fcntl(from_child_w, fcntl.F_DUPFD, 20)
        os.close(to_child_r)
        os.close(from_child_w)
        script = f'exec "$0" "$@" 3<&{r_hi} 4>&{w_hi} {r_hi}<&- {w_hi}>&-'
        self._proc = subprocess.Popen(
            ["/bin/bash", "-c", script, str(executable), *FLAGS,
             f"--user-data-dir={user_data_dir}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            pass_fds=(r_hi, w_hi),
        )
        os.close(r_hi)
        os.close(w_hi)
        self._out = to_child_w
        self._in = from_child_r
        self._buf = b""
        self._next_id = 0
        self.events: list[dict[str, Any]] = []

    # -- transport ------------------------------------------------------------------------
    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise CdpError("timed out waiting for the browser")
            ready, _, _ = select.select([self._in], [], [], left)
            if not ready:
                continue
            chunk = os.read(self._in, 1 << 20)
            if not chunk:
                err = self._proc.stderr.read().decode(errors="replace") if self._proc.stderr \
                    else ""
                raise CdpError(f"the browser closed the pipe: {err[-2000:]}")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        msg: dict[str, Any] = json.loads(raw)
        return msg

    def send(self, method: str, params: dict[str, Any] | None = None,
             session: str | None = None) -> dict[str, Any]:
        """Send a command and wait for its result (events meanwhile go to :attr:`events`)."""
        self._next_id += 1
        mid = self._next_id
        msg: dict[str, Any] = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._out, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == mid:
                if "error" in reply:
                    raise CdpError(f"{method}: {reply['error']}")
                result: dict[str, Any] = reply.get("result", {})
                return result
            if "method" in reply:
                self.events.append(reply)

    def wait_for(self, predicate: Callable[[dict[str, Any]], bool],
                 timeout: float | None = None) -> dict[str, Any]:
        """The first event (already received or arriving) for which ``predicate`` holds."""
        for ev in self.events:
            if predicate(ev):
                return ev
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            msg = self._read_message(deadline)
            if "method" in msg:
                self.events.append(msg)
                if predicate(msg):
                    return msg

    def close(self) -> None:
        """Ask the browser to quit, then make sure it has."""
        with contextlib.suppress(CdpError, OSError):
            self.send("Browser.close")
        try:
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=10)
        for fd in (self._out, self._in):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self._proc.stderr:
            self._proc.stderr.close()

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_page(browser: Browser, url: str, width: int = 1280,
              height: int = 900) -> tuple[str, dict[str, Any]]:
    """Open ``url`` in a new tab with console, log and network events on; returns
    ``(session id, load event)`` once the page's load event fired."""
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.send("Target.attachToTarget", {"targetId": target, "flatten": True})[
        "sessionId"]
    for domain in ("Page", "Runtime", "Log", "Network"):
        browser.send(f"{domain}.enable", session=session)
    browser.send("Emulation.setDeviceMetricsOverride",
                 {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
                 session=session)
    browser.send("Page.navigate", {"url": url}, session=session)
    loaded = browser.wait_for(lambda e: e.get("method") == "Page.loadEventFired"
                              and e.get("sessionId") == session)
    return session, loaded


def evaluate(browser: Browser, session: str, expression: str) -> Any:
    """The JSON value of a JavaScript expression in the page."""
    res = browser.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                            "awaitPromise": True}, session=session)
    if "exceptionDetails" in res:
        raise CdpError(f"evaluate: {res['exceptionDetails']}")
    return res.get("result", {}).get("value")
