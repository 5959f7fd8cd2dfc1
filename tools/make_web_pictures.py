"""The README's pictures of `fapplayer export` and `fapplayer view` (needs Chromium; run by hand):

    .venv/bin/python tools/make_web_pictures.py [--out renders]

- renders/view.png: the viewer's page (`fapplayer view`) in headless Chromium, 960x600, with its
  timeline, playing the demonstration stream, three-quarter view;
- renders/gltf_vs_play.png: the same frame rendered by `fapplayer play` (left) and by the page
  from the exported .glb (right), front and three-quarter at 480x360, antialiased as with a GPU
  (`?aa=1`); the SSIM of each pair is printed (and drawn under it).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.animate import Animator  # noqa: E402
from fapplayer.stream.demo import demo_stream  # noqa: E402
from fapplayer.heads import default_face  # noqa: E402
from fapplayer.output.compare import compare_images  # noqa: E402
from fapplayer.images import save_png  # noqa: E402
from fapplayer.render import Renderer  # noqa: E402
from fapplayer.web.headless import Chromium  # noqa: E402
from fapplayer.web.server import Viewer, ViewServer  # noqa: E402


def strongest_frame(stream) -> int:
    """The frame where the demonstration's expression is strongest."""
    held = stream.held_highlevel()
    return int(np.argmax(held["expression_intensity1"] + held["expression_intensity2"]))


def main() -> int:
    """Write the two pictures and print the SSIM of each pair."""
    from PIL import Image, ImageDraw

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "renders"))
    args = parser.parse_args()
    out = Path(args.out)
    face = default_face()
    animator = Animator(face)
    stream = demo_stream()
    k = strongest_frame(stream)
    server = ViewServer(Viewer(animator=animator, stream=stream))
    server.start()
    try:
        with Chromium((960, 600)) as browser:
            browser.open(server.url + "?view=three-quarter&aa=1")
            browser.evaluate(f"window.fapplayer.show({k / stream.fps!r})")
            save_png(browser.screenshot(), out / "view.png")
            print(f"wrote {out / 'view.png'}: frame {k} of the demonstration stream")
        size = (480, 360)
        pose = next(animator.frames(stream, only=[k]))
        rows = []
        with Chromium(size) as browser:
            for view in ("front", "three-quarter"):
                with Renderer(face, size, view=view) as renderer:
                    offline = np.array(renderer.render(pose.parts))
                browser.open(server.url + f"?size={size[0]}x{size[1]}&view={view}&aa=1")
                browser.evaluate(f"window.fapplayer.show({float(pose.time)!r})")
                page = browser.screenshot()
                score = compare_images(offline, page)
                print(f"{view}: {score.summary()}")
                pair = Image.new("RGB", (2 * size[0], size[1] + 22), (255, 255, 255))
                pair.paste(Image.fromarray(offline), (0, 0))
                pair.paste(Image.fromarray(page), (size[0], 0))
                ImageDraw.Draw(pair).text((8, size[1] + 5), f"{view}: fapplayer play (left), the exported .glb in "
                                          f"the page (right), SSIM {score.ssim:.3f}", fill=(0, 0, 0))
                rows.append(np.asarray(pair))
        save_png(np.concatenate(rows), out / "gltf_vs_play.png")
        print(f"wrote {out / 'gltf_vs_play.png'}")
    finally:
        server.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
