"""`fapplayer view`: a local HTTP server for the viewer page, on 127.0.0.1 and a free port.

It serves only its own files and what the user named: the page, the vendored three.js and
viewer.js (static/, nothing outside it), the scene (the face, animated by the stream given, as
`fapplayer export` writes it), the audio file given, and it turns a .fap the page posts
(dropped on it) into a scene with `fapplayer.read_fap`, so the page plays every dialect Python
reads with Python's values. Requests naming another host are refused (a page elsewhere cannot
reach it through a DNS name pointed at 127.0.0.1).
"""
from __future__ import annotations

import mimetypes
import os
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

from typing import TYPE_CHECKING

from ..errors import FapplayerError
from .page import served_page, static_dir

if TYPE_CHECKING:
    from ..animate import Animator
    from ..face import FaceModel
    from ..stream import FapStream

#: The largest .fap the page may post (a 10-minute stream at 25 fps with every FAP is about 20 MB).
MAX_STREAM_BYTES = 64 * 1024 * 1024
HOST = "127.0.0.1"
TYPES = {".js": "text/javascript; charset=utf-8", ".html": "text/html; charset=utf-8", ".glb": "model/gltf-binary",
         ".wav": "audio/wav", ".mp3": "audio/mpeg", ".ogg": "audio/ogg", ".flac": "audio/flac", ".m4a": "audio/mp4"}


class Viewer:
    """What the server shows: a face's LinearRig, the current scene (.glb bytes) and the audio."""

    def __init__(self, *, face: FaceModel | None = None, animator: Animator | None = None,
                 stream: FapStream | None = None, audio: str | os.PathLike | None = None):
        from ..export.animation import rig_for

        self.rig = rig_for(face, animator)
        self.audio = Path(audio) if audio is not None else None
        self.lock = threading.Lock()
        self.warnings: list[str] = []
        self.scene = self.make_scene(stream)

    def make_scene(self, stream: FapStream | None) -> bytes:
        """The .glb of the face animated by `stream` (None: the face at rest)."""
        from ..export.animation import fit_stream, glb_bytes

        with self.lock:
            if stream is None:
                return glb_bytes(self.rig)
            if stream.n_frames == 0:
                raise FapplayerError("the stream has no frames", stream.source)
            self.rig.animator.clear_warnings()
            audio = None if self.audio is None else {"uri": self.audio.name, "offset": 0.0}
            data = glb_bytes(self.rig, stream, fit_stream(self.rig, stream), audio=audio)
            self.warnings = list(stream.warnings) + list(self.rig.animator.warnings)
            return data

    def read_posted(self, data: bytes, name: str) -> bytes:
        """A posted .fap's scene (it becomes the current one); a bad stream raises FapFormatError."""
        from ..stream import parse_fap

        self.scene = self.make_scene(parse_fap(data, source=name))
        return self.scene


class ViewServer(ThreadingHTTPServer):
    """The viewer's HTTP server on 127.0.0.1 (port 0: a free one); `url` is the page."""

    daemon_threads = True

    def __init__(self, viewer: Viewer, port: int = 0):
        super().__init__((HOST, port), Handler)
        self.viewer = viewer
        self.page = served_page(audio=viewer.audio is not None).encode("utf-8")
        self.static = static_dir().resolve()

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{HOST}:{self.server_address[1]}/"

    def allowed_host(self, host: str | None) -> bool:
        """Whether a request's Host header names this server (127.0.0.1 or localhost, this port)."""
        port = self.server_address[1]
        return host in (f"{HOST}:{port}", f"localhost:{port}")

    def handle_error(self, request, client_address) -> None:
        """A page that went away mid-answer (a reload, a closed tab) is no error; anything else is one line."""
        import sys

        error = sys.exc_info()[1]
        if isinstance(error, (BrokenPipeError, ConnectionResetError, ConnectionAbortedError, TimeoutError)):
            return
        print(f"warning: fapplayer view: a request failed: {type(error).__name__}: {error}", file=sys.stderr)

    def start(self) -> threading.Thread:
        """Serve in a background thread (tests, benchmarks); `shutdown()` stops it."""
        thread = threading.Thread(target=self.serve_forever, name="fapplayer-view", daemon=True)
        thread.start()
        return thread


class Handler(BaseHTTPRequestHandler):
    """Routes: / (the page), /static/... (its files), /scene.glb, /audio, POST /stream?name=NAME."""

    server: ViewServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format, *args) -> None:  # noqa: A002 - the base class's name
        pass  # a request log on the terminal helps nobody running a local viewer

    def _send(self, status: int, body: bytes, kind: str = "text/plain; charset=utf-8") -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _refuse(self, status: int, text: str) -> None:
        self._send(status, (text + "\n").encode("utf-8"))

    def _checked(self) -> bool:
        if not self.server.allowed_host(self.headers.get("Host")):
            self._refuse(HTTPStatus.FORBIDDEN, "error: this server answers only to 127.0.0.1 and localhost")
            return False
        return True

    def do_HEAD(self) -> None:  # noqa: N802 - http.server's name
        self.do_GET()

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        if not self._checked():
            return
        path = unquote(urlsplit(self.path).path)
        viewer = self.server.viewer
        if path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, self.server.page, TYPES[".html"])
        elif path == "/scene.glb":
            self._send(HTTPStatus.OK, viewer.scene, TYPES[".glb"])
        elif path == "/audio" and viewer.audio is not None:
            try:
                data = viewer.audio.read_bytes()
            except OSError as exc:
                self._refuse(HTTPStatus.NOT_FOUND, f"error: {viewer.audio}: {exc.strerror or exc}")
                return
            kind = (TYPES.get(viewer.audio.suffix.lower()) or mimetypes.guess_type(viewer.audio.name)[0]
                    or "application/octet-stream")
            self._send(HTTPStatus.OK, data, kind)
        elif path.startswith("/static/"):
            self._static(path[len("/static/"):])
        else:
            self._refuse(HTTPStatus.NOT_FOUND, "error: not found")

    def _static(self, relative: str) -> None:
        root = self.server.static
        target = (root / relative).resolve()
        if root not in target.parents or not target.is_file() or target.suffix not in TYPES:
            self._refuse(HTTPStatus.NOT_FOUND, "error: not found")
            return
        self._send(HTTPStatus.OK, target.read_bytes(), TYPES[target.suffix])

    def do_POST(self) -> None:  # noqa: N802 - http.server's name
        if not self._checked():
            return
        url = urlsplit(self.path)
        if url.path != "/stream":
            self._refuse(HTTPStatus.NOT_FOUND, "error: not found")
            return
        name = os.path.basename(parse_qs(url.query).get("name", ["dropped.fap"])[0]) or "dropped.fap"
        try:
            length = int(self.headers.get("Content-Length", ""))
        except ValueError:
            self._refuse(HTTPStatus.LENGTH_REQUIRED, "error: the stream's length is missing")
            return
        if not 0 <= length <= MAX_STREAM_BYTES:
            self._refuse(HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                         f"error: {name}: {length} bytes is more than a .fap stream of {MAX_STREAM_BYTES // 2**20} MB")
            return
        data = self.rfile.read(length)
        try:
            scene = self.server.viewer.read_posted(data, name)
        except FapplayerError as exc:
            self._refuse(HTTPStatus.BAD_REQUEST, f"error: {exc.user_message()}")
            return
        except Exception as exc:  # a bug of ours: one line for the page, the server keeps serving
            self._refuse(HTTPStatus.INTERNAL_SERVER_ERROR, f"error: internal error: {type(exc).__name__}: {exc}")
            return
        self._send(HTTPStatus.OK, scene, TYPES[".glb"])
