"""The local HTTP servers of our pages, on 127.0.0.1 and a free port: `fapplayer view` here, the
personalisation page (`fapplayer fit --interactive`) in studio.py.

`LocalServer` is what they share. It serves only its own files and what the user named: its
page, the vendored three.js and the page scripts (static/, nothing outside it), and what its
`get` and `post` answer. Requests naming another host are refused (a page elsewhere cannot
reach it through a DNS name pointed at 127.0.0.1), and so are posts from another origin (a page
elsewhere cannot make the user's browser post to it). A failure is one `error:` line.

The viewer's server (`ViewServer`) answers the scene (the face, animated by the stream given,
as `fapplayer export` writes it) and the audio file given, and turns a .fap the page posts
(dropped on it) into a scene with `fapplayer.read_fap`, so the page plays every dialect Python
reads with Python's values.
"""
from __future__ import annotations

import mimetypes
import os
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

from typing import TYPE_CHECKING, Callable, NamedTuple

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


class Reply(NamedTuple):
    """An answer: HTTP status, body, content type."""

    status: int
    body: bytes
    kind: str = "text/plain; charset=utf-8"


def refusal(status: int, text: str) -> Reply:
    """A one-line plain-text answer (an `error:` line for the page to show)."""
    return Reply(status, (text + "\n").encode("utf-8"))


class LocalServer(ThreadingHTTPServer):
    """A page's HTTP server on 127.0.0.1 (port 0: a free one); `url` is the page. Subclasses answer
    `get` and `post`; /static/ (the page's own files) is answered here."""

    daemon_threads = True
    name = "fapplayer"  # who prints a warning

    def __init__(self, port: int = 0):
        super().__init__((HOST, port), Handler)
        self.static = static_dir().resolve()

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{HOST}:{self.server_address[1]}/"

    def allowed_host(self, host: str | None) -> bool:
        """Whether a request's Host header names this server (127.0.0.1 or localhost, this port)."""
        port = self.server_address[1]
        return host in (f"{HOST}:{port}", f"localhost:{port}")

    def allowed_origin(self, origin: str | None, site: str | None) -> bool:
        """Whether a post comes from this server's own page (or from no page at all: a script, a test)."""
        if site not in (None, "same-origin", "none"):
            return False
        return origin is None or origin.startswith("http://") and self.allowed_host(origin[len("http://"):])

    def handle_error(self, request, client_address) -> None:
        """A page that went away mid-answer (a reload, a closed tab) is no error; anything else is one line."""
        import sys

        error = sys.exc_info()[1]
        if isinstance(error, (BrokenPipeError, ConnectionResetError, ConnectionAbortedError, TimeoutError)):
            return
        print(f"warning: {self.name}: a request failed: {type(error).__name__}: {error}", file=sys.stderr)

    def start(self) -> threading.Thread:
        """Serve in a background thread (tests, benchmarks); `shutdown()` stops it."""
        thread = threading.Thread(target=self.serve_forever, name=self.name, daemon=True)
        thread.start()
        return thread

    def static_file(self, relative: str) -> Reply:
        """A file of static/ (nothing outside it, only the kinds a page loads)."""
        target = (self.static / relative).resolve()
        if self.static not in target.parents or not target.is_file() or target.suffix not in TYPES:
            return refusal(HTTPStatus.NOT_FOUND, "error: not found")
        return Reply(HTTPStatus.OK, target.read_bytes(), TYPES[target.suffix])

    def get(self, path: str, query: dict[str, list[str]]) -> Reply | None:
        """The answer to GET `path` (None: not found)."""
        return None

    def post(self, path: str, query: dict[str, list[str]], length: int, read: Callable[[], bytes]) -> Reply | None:
        """The answer to POST `path` with a body of `length` bytes that `read()` returns (None: not found).
        A FapplayerError raised is answered as its one `error:` line."""
        return None


class ViewServer(LocalServer):
    """The viewer's HTTP server on 127.0.0.1: /, /scene.glb, /audio, POST /stream?name=NAME."""

    name = "fapplayer view"

    def __init__(self, viewer: Viewer, port: int = 0):
        super().__init__(port)
        self.viewer = viewer
        self.page = served_page(audio=viewer.audio is not None).encode("utf-8")

    def get(self, path: str, query: dict[str, list[str]]) -> Reply | None:
        """The page, the scene and the audio."""
        viewer = self.viewer
        if path in ("/", "/index.html"):
            return Reply(HTTPStatus.OK, self.page, TYPES[".html"])
        if path == "/scene.glb":
            return Reply(HTTPStatus.OK, viewer.scene, TYPES[".glb"])
        if path == "/audio" and viewer.audio is not None:
            try:
                data = viewer.audio.read_bytes()
            except OSError as exc:
                return refusal(HTTPStatus.NOT_FOUND, f"error: {viewer.audio}: {exc.strerror or exc}")
            kind = (TYPES.get(viewer.audio.suffix.lower()) or mimetypes.guess_type(viewer.audio.name)[0]
                    or "application/octet-stream")
            return Reply(HTTPStatus.OK, data, kind)
        return None

    def post(self, path: str, query: dict[str, list[str]], length: int, read: Callable[[], bytes]) -> Reply | None:
        """A dropped .fap: its scene."""
        if path != "/stream":
            return None
        name = os.path.basename(query.get("name", ["dropped.fap"])[0]) or "dropped.fap"
        if not 0 <= length <= MAX_STREAM_BYTES:
            limit = MAX_STREAM_BYTES // 2**20
            return refusal(HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                           f"error: {name}: {length} bytes is more than a .fap stream of {limit} MB")
        return Reply(HTTPStatus.OK, self.viewer.read_posted(read(), name), TYPES[".glb"])


class Handler(BaseHTTPRequestHandler):
    """Checks a request (host, origin, length), answers /static/ and asks the server for the rest."""

    server: LocalServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format, *args) -> None:  # noqa: A002 - the base class's name
        pass  # a request log on the terminal helps nobody running a local page

    def _send(self, reply: Reply) -> None:
        self.send_response(reply.status)
        self.send_header("Content-Type", reply.kind)
        self.send_header("Content-Length", str(len(reply.body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(reply.body)

    def _checked(self) -> bool:
        if not self.server.allowed_host(self.headers.get("Host")):
            self._send(refusal(HTTPStatus.FORBIDDEN, "error: this server answers only to 127.0.0.1 and localhost"))
            return False
        return True

    def _answer(self, ask: Callable[[], Reply | None]) -> None:
        try:
            reply = ask()
        except FapplayerError as exc:
            reply = refusal(HTTPStatus.BAD_REQUEST, f"error: {exc.user_message()}")
        except KeyboardInterrupt:  # a stop signal the work met again (stopping.raise_if_stopped): it unwound
            reply = refusal(HTTPStatus.SERVICE_UNAVAILABLE, "error: the server is stopping")
        except Exception as exc:  # a bug of ours: one line for the page, the server keeps serving
            reply = refusal(HTTPStatus.INTERNAL_SERVER_ERROR, f"error: internal error: {type(exc).__name__}: {exc}")
        self._send(reply if reply is not None else refusal(HTTPStatus.NOT_FOUND, "error: not found"))

    def do_HEAD(self) -> None:  # noqa: N802 - http.server's name
        self.do_GET()

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        if not self._checked():
            return
        url = urlsplit(self.path)
        path = unquote(url.path)
        if path.startswith("/static/"):
            self._send(self.server.static_file(path[len("/static/"):]))
            return
        self._answer(lambda: self.server.get(path, parse_qs(url.query)))

    def do_POST(self) -> None:  # noqa: N802 - http.server's name
        if not self._checked():
            return
        if not self.server.allowed_origin(self.headers.get("Origin"), self.headers.get("Sec-Fetch-Site")):
            self._send(refusal(HTTPStatus.FORBIDDEN, "error: this server takes posts from its own page only"))
            return
        url = urlsplit(self.path)
        try:
            length = int(self.headers.get("Content-Length", ""))
        except ValueError:
            self._send(refusal(HTTPStatus.LENGTH_REQUIRED, "error: the request's length is missing"))
            return
        body: list[bytes] = []

        def read() -> bytes:
            if not body:
                body.append(self.rfile.read(length))
            return body[0]

        self._answer(lambda: self.server.post(unquote(url.path), parse_qs(url.query), length, read))
        if not body:  # the body left unread would be taken for the next request
            self.close_connection = True
