"""A headless Chromium driven over the DevTools protocol on a pipe, with the standard library only.

For the browser test of report.html and its benchmark: :class:`Browser` starts Debian's
``chromium`` with no network (no proxy reachable, every host name unresolvable, no background
or component traffic) and a new empty profile, and speaks the protocol over
``--remote-debugging-pipe`` (file descriptors 3 and 4 of the browser, JSON messages ended by a
NUL byte): no port, no websocket, nothing to install. Every console error, uncaught exception and
log error of the page is collected in :attr:`Browser.errors`, every request it makes in
:attr:`Browser.requests`.
"""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time

#: The flags of a browser that reaches nothing: headless, no sandbox (CI containers run as root),
#: software rendering, no network of its own, no first-run or profile sync.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars",
         "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
         "--proxy-server=127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND",
         "--remote-debugging-pipe")


#: Run as ``python -c``: the pipe ends given by number moved to 3 and 4 (through numbers >= 10,
#: so neither lands on the other), then the browser in this process.
_TRAMPOLINE = ("import fcntl, os, sys\n"
               "r, w = (fcntl.fcntl(int(fd), fcntl.F_DUPFD, 10) for fd in sys.argv[1:3])\n"
               "os.dup2(r, 3)\nos.dup2(w, 4)\n"
               "[os.close(fd) for fd in {r, w, int(sys.argv[1]), int(sys.argv[2])} - {3, 4}]\n"
               "os.execv(sys.argv[3], sys.argv[3:])\n")


def chromium_path() -> str | None:
    """The chromium executable on PATH (Debian's package), or None."""
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


class BrowserError(RuntimeError):
    """The browser did not answer as the protocol says (crashed, timed out, an error reply)."""


class Browser:
    """One headless Chromium with one page; use as a context manager."""

    def __init__(self, width: int = 1400, height: int = 1000, timeout_s: float = 60.0):
        exe = chromium_path()
        if exe is None:
            raise BrowserError("chromium is not installed (apt-get install chromium)")
        self.timeout_s = timeout_s
        self._tmp = tempfile.mkdtemp(prefix="cm-chromium-")
        self.profile = os.path.join(self._tmp, "profile")  # new and empty: the browser makes it
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # a small trampoline puts the two pipe ends on the descriptors 3 and 4 that the flag reads
        # (a shell cannot: dash takes no descriptor above 9, and under pytest they are higher)
        cmd = [sys.executable, "-c", _TRAMPOLINE, str(to_browser_r), str(from_browser_w), exe, *FLAGS,
               f"--user-data-dir={self.profile}", f"--window-size={width},{height}", "about:blank"]
        # its own process group: a browser that does not close is ended with all its helpers;
        # its log into a file (a pipe nobody reads would fill and stop it)
        self._log = os.path.join(self._tmp, "stderr.log")
        with open(self._log, "wb") as log:
            self.proc = subprocess.Popen(cmd, pass_fds=(to_browser_r, from_browser_w), stdin=subprocess.DEVNULL,
                                         stdout=subprocess.DEVNULL, stderr=log, start_new_session=True)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buffer = b""
        self._next_id = 0
        self._events: list[dict] = []
        self.errors: list[str] = []
        self.requests: list[str] = []
        try:
            self.session = self._attach(width, height)
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._send("Browser.close", {}, session=None)
                self.proc.wait(timeout=10)
            except (BrowserError, OSError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait()
        for fd in (self._to_browser, self._from_browser):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self._tmp, ignore_errors=True)

    # --- the protocol ---------------------------------------------------------------------------

    def _attach(self, width: int, height: int) -> str:
        targets = self.call("Target.getTargets", session=None)["targetInfos"]
        pages = [t for t in targets if t["type"] == "page"]
        target = pages[0]["targetId"] if pages else self.call("Target.createTarget", {"url": "about:blank"},
                                                               session=None)["targetId"]
        session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True}, session=None)["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable", session=session)
        self.call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1,
                                                         "mobile": False}, session=session)
        return session

    def _send(self, method: str, params: dict, session: str | None) -> int:
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        data = json.dumps(message).encode("utf-8") + b"\0"
        try:
            while data:
                data = data[os.write(self._to_browser, data):]
        except BrokenPipeError:
            raise BrowserError(f"{method}: the browser has gone: " + self._stderr_tail()) from None
        return self._next_id

    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError("the browser did not answer in time")
            ready, _, _ = select.select([self._from_browser], [], [], left)
            if not ready:
                continue
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise BrowserError("the browser closed the pipe (crashed?): " + self._stderr_tail())
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def _stderr_tail(self) -> str:
        try:
            self.proc.wait(timeout=5)
            with open(self._log, "rb") as log:
                return log.read().decode("utf-8", "replace")[-2000:]
        except (OSError, subprocess.TimeoutExpired):
            return ""

    def _note(self, event: dict) -> None:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.exceptionThrown":
            details = params["exceptionDetails"]
            self.errors.append("exception: " + details.get("exception", {}).get("description", details.get("text", "")))
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            self.errors.append("console.error: " + " ".join(str(a.get("value", a.get("description", "")))
                                                            for a in params.get("args", [])))
        elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
            self.errors.append(f"log ({params['entry'].get('source')}): {params['entry'].get('text')}")
        elif method == "Network.requestWillBeSent":
            self.requests.append(params["request"]["url"])
        self._events.append(event)

    def call(self, method: str, params: dict | None = None, session: str | None | type = ...) -> dict:
        """Send one command and wait for its reply (events meanwhile are noted)."""
        if session is ...:
            session = self.session
        wanted = self._send(method, params or {}, session)
        deadline = time.monotonic() + self.timeout_s
        while True:
            message = self._read_message(deadline)
            if message.get("id") == wanted:
                if "error" in message:
                    raise BrowserError(f"{method}: {message['error']}")
                return message.get("result", {})
            if "method" in message:
                self._note(message)

    def wait_event(self, method: str, timeout_s: float | None = None) -> dict:
        """Wait for the next event ``method`` (or one already received and not yet waited for)."""
        for i, event in enumerate(self._events):
            if event.get("method") == method:
                return self._events.pop(i)
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            message = self._read_message(deadline)
            if "method" in message:
                self._note(message)
                if message["method"] == method:
                    self._events.remove(message)
                    return message

    # --- what a test does -----------------------------------------------------------------------

    def open(self, url: str) -> None:
        """Navigate to ``url`` and wait for its load event."""
        self._events.clear()
        self.call("Page.navigate", {"url": url})
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (awaited if it is a promise)."""
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in result:
            raise BrowserError(f"{expression}: {result['exceptionDetails'].get('exception', {}).get('description')}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float = 30.0):
        """Poll ``expression`` until it is truthy; its value."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise BrowserError(f"{expression}: still {value!r} after {timeout_s} s")
            time.sleep(0.05)

    def screenshot(self, clip: dict | None = None) -> bytes:
        """PNG bytes of the viewport, or of ``clip`` (x, y, width, height in CSS px)."""
        params: dict = {"format": "png"}
        if clip is not None:
            params["clip"] = {**clip, "scale": 1}
            params["captureBeyondViewport"] = True
        return base64.b64decode(self.call("Page.captureScreenshot", params)["data"])
