"""Headless Chromium driven through the DevTools protocol, for the viewer's tests, benchmark and screenshots.

Our own small client (a WebSocket over the standard library, RFC 6455, and a few DevTools
commands) rather than Playwright: the tests need to open a page, evaluate JavaScript, set the
viewport and take a screenshot; Playwright for Python would add its bundled Node.js driver to
the test dependencies, its own browser download does not work offline, and given the system
Chromium it drives it through the same protocol. Software WebGL runs on SwiftShader (`FLAGS`).
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import urlsplit

if TYPE_CHECKING:
    import numpy as np

#: Flags that make headless Chromium work here: software WebGL (SwiftShader through ANGLE), no
#: sandbox (containers run as root), nothing fetched from the network, a fresh profile.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-quic", "--autoplay-policy=no-user-gesture-required", "--mute-audio",
         "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
         "--disable-backgrounding-occluded-windows", "--allow-file-access-from-files")
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


class BrowserError(RuntimeError):
    """Chromium could not be started or driven, or the page threw."""


def find_chromium() -> str | None:
    """The Chromium to drive: $FAPPLAYER_CHROMIUM, else the first of CANDIDATES on PATH."""
    given = os.environ.get("FAPPLAYER_CHROMIUM")
    if given:
        return given if shutil.which(given) else None
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


class WebSocket:
    """A client WebSocket (RFC 6455) on a socket: text messages out, whole messages in."""

    def __init__(self, url: str, timeout: float = 60.0):
        parts = urlsplit(url)
        self.sock = socket.create_connection((parts.hostname, parts.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode("ascii")
        request = (f"GET {parts.path or '/'} HTTP/1.1\r\nHost: {parts.hostname}:{parts.port}\r\nUpgrade: websocket\r\n"
                   f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
        self.sock.sendall(request.encode("ascii"))
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise BrowserError("the DevTools socket closed during the handshake")
            head += chunk
        head, _, self.pending = head.partition(b"\r\n\r\n")
        if not head.startswith(b"HTTP/1.1 101"):
            raise BrowserError(f"DevTools refused the WebSocket: {head.splitlines()[0].decode(errors='replace')}")

    def _read(self, n: int) -> bytes:
        while len(self.pending) < n:
            chunk = self.sock.recv(max(65536, n - len(self.pending)))
            if not chunk:
                raise BrowserError("the DevTools socket closed")
            self.pending += chunk
        out, self.pending = self.pending[:n], self.pending[n:]
        return out

    def send(self, text: str) -> None:
        """One masked text frame (a client must mask)."""
        data = text.encode("utf-8")
        header = bytearray([0x81])
        n = len(data)
        if n < 126:
            header.append(0x80 | n)
        elif n < 65536:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(bytes(header) + mask + _mask(data, mask))

    def receive(self) -> str:
        """The next whole text message (fragments joined; pings answered)."""
        message = b""
        while True:
            b0, b1 = self._read(2)
            opcode, length = b0 & 0x0F, b1 & 0x7F
            if length == 126:
                length = struct.unpack(">H", self._read(2))[0]
            elif length == 127:
                length = struct.unpack(">Q", self._read(8))[0]
            mask = self._read(4) if b1 & 0x80 else None
            payload = self._read(length)
            if mask:
                payload = _mask(payload, mask)
            if opcode == 0x8:
                raise BrowserError("DevTools closed the connection")
            if opcode == 0x9:
                self._control(0xA, payload)
                continue
            if opcode in (0x1, 0x0, 0x2):
                message += payload
                if b0 & 0x80:
                    return message.decode("utf-8")

    def _control(self, opcode: int, payload: bytes) -> None:
        mask = os.urandom(4)
        self.sock.sendall(bytes([0x80 | opcode, 0x80 | len(payload)]) + mask + _mask(payload, mask))

    def close(self) -> None:
        """Close the socket (without the closing handshake: the browser goes next)."""
        try:
            self.sock.close()
        except OSError:
            pass


def _mask(data: bytes, mask: bytes) -> bytes:
    import numpy as np

    a = np.frombuffer(data, np.uint8)
    m = np.resize(np.frombuffer(mask, np.uint8), len(a))
    return (a ^ m).tobytes()


class Chromium:
    """A headless Chromium with one page: `open(url)`, `evaluate(js)`, `screenshot()`; a context manager."""

    def __init__(self, size: tuple[int, int] = (640, 480), executable: str | None = None, timeout: float = 120.0):
        self.executable = executable or find_chromium()
        if self.executable is None:
            raise BrowserError("no Chromium found (Debian: apt-get install chromium; or set FAPPLAYER_CHROMIUM)")
        self.size = size
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="fapplayer-chromium-")
        self.errors: list[str] = []
        self.console: list[str] = []
        self._id = 0
        self.process = subprocess.Popen(
            [self.executable, *FLAGS, f"--user-data-dir={self.profile}", "--remote-debugging-port=0",
             f"--window-size={size[0]},{size[1]}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            port, _ = self._devtools_port()
            self.socket = WebSocket(self._page_socket(port), timeout)
            self.call("Page.enable")
            self.call("Runtime.enable")
            self.call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1,
                      mobile=False)
        except BaseException:
            self.close()
            raise

    def _devtools_port(self) -> tuple[int, str]:
        marker = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise BrowserError(f"{self.executable} exited at start (status {self.process.returncode})")
            try:
                lines = marker.read_text().split()
                if len(lines) >= 2:
                    return int(lines[0]), lines[1]
            except (OSError, ValueError):
                pass
            time.sleep(0.05)
        raise BrowserError(f"{self.executable} did not open its DevTools port within 30 s")

    def _page_socket(self, port: int) -> str:
        import urllib.request

        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as response:
                    pages = [t for t in json.load(response) if t.get("type") == "page"]
                if pages:
                    return pages[0]["webSocketDebuggerUrl"]
            except OSError:
                pass
            time.sleep(0.05)
        raise BrowserError("Chromium opened no page")

    def call(self, method: str, **params) -> dict:
        """Send one DevTools command and wait for its result (events meanwhile are recorded)."""
        self._id += 1
        self.socket.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.receive())
            if message.get("id") == self._id:
                if "error" in message:
                    raise BrowserError(f"{method}: {message['error'].get('message')}")
                return message.get("result", {})
            self._event(message)

    def _event(self, message: dict) -> None:
        method, params = message.get("method"), message.get("params", {})
        if method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text")
            self.errors.append(str(text))
        elif method == "Runtime.consoleAPICalled":
            args = " ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", []))
            self.console.append(f"{params.get('type')}: {args}")
            if params.get("type") == "error":
                self.errors.append(args)

    def evaluate(self, expression: str, *, wait: bool = True) -> object:
        """The value of a JavaScript expression in the page (a promise is awaited); page errors raise."""
        result = self.call("Runtime.evaluate", expression=expression, awaitPromise=wait, returnByValue=True,
                           timeout=int(self.timeout * 1000))
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise BrowserError(f"the page threw: {text}")
        return result.get("result", {}).get("value")

    def open(self, url: str, ready: str | None = "window.fapplayer.ready") -> None:
        """Load `url` and wait until the page has loaded (and `ready`, a promise or value, holds)."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + self.timeout
        while self.evaluate("document.readyState") != "complete":
            if time.monotonic() > deadline:
                raise BrowserError(f"{url} did not load within {self.timeout:.0f} s")
            time.sleep(0.05)
        if ready:
            # The page's script may not have run yet: wait until `ready` can be evaluated at all.
            probe = f"(() => {{ try {{ return ({ready}) !== undefined; }} catch (e) {{ return false; }} }})()"
            while self.evaluate(probe, wait=False) is not True:
                if time.monotonic() > deadline:
                    raise BrowserError(f"{url}: {ready} never appeared; page errors: {self.errors}")
                time.sleep(0.05)
            self.evaluate(ready)

    def screenshot(self) -> "np.ndarray":
        """The page as (h, w, 3) uint8 RGB."""
        import io

        import numpy as np
        from PIL import Image

        data = self.call("Page.captureScreenshot", format="png")["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))

    def close(self) -> None:
        """End the browser and remove its profile."""
        sock = getattr(self, "socket", None)
        if sock is not None:
            sock.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        try:
            # Its helper processes (renderer, GPU, zygote) are in the session it was started in.
            os.killpg(self.process.pid, signal.SIGKILL)
        except OSError:
            pass
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> "Chromium":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
