"""The README's picture of `fapplayer fit --interactive` (needs Chromium and the photos extra; run by hand):

    .venv/bin/python tools/make_studio_picture.py [--out renders] [--side SIDE.png]

renders/studio.png: the personalisation page in headless Chromium, 900x520, on scikit-image's
`astronaut` (a NASA photo, public domain) with the points the detector found, the nose tip
selected, its point in the three views. The page is the command's own (`fapplayer fit
--interactive --no-browser`, run in a temporary folder, stopped with Ctrl-C, nothing saved).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.files import atomic_path  # noqa: E402
from fapplayer.web.headless import Chromium  # noqa: E402

SIZE = (900, 520)


def main() -> int:
    """Start the page on the astronaut, draw it, write the picture."""
    from PIL import Image
    from skimage import data

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "renders"))
    parser.add_argument("--side", help="a side photo to show as well")
    args = parser.parse_args()
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as folder:
        photo = Path(folder) / "astronaut.png"
        Image.fromarray(data.astronaut()).save(photo)
        command = [sys.executable, "-m", "fapplayer", "fit", "--interactive", "--no-browser", "--front", photo.name,
                   "-o", "me.glb"]
        if args.side:
            command += ["--side", str(Path(args.side).resolve())]
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
        server = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, env=env, cwd=folder)
        try:
            url = None
            for line in server.stdout:
                url = next((w for w in line.split() if w.startswith("http://127.0.0.1:")), None)
                if url:
                    break
            if url is None:
                raise SystemExit("fapplayer fit --interactive printed no address")
            with Chromium(SIZE) as browser:
                browser.open(url + f"?size={SIZE[0]}x{SIZE[1]}", ready="window.studio.ready")
                browser.evaluate("window.studio.settled()")
                browser.evaluate("window.studio.select('front', '9.3')")
                browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
                target = out / "studio.png"
                # full colour: a 256-colour palette spent on the page's greys lost the photo's skin tones
                with atomic_path(target) as tmp:
                    Image.fromarray(browser.screenshot()).save(tmp, format="PNG", optimize=True)
                print(f"wrote {target}")
        finally:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(60)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
