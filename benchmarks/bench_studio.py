"""How fast the personalisation page answers a drag, in headless Chromium on software WebGL
(run by hand; not a test).

    .venv/bin/python benchmarks/bench_studio.py [--rounds 3] [--no-identity]

The photos are renders of the built-in head (front and profile) with its feature points
projected by the renderer's camera, given as points (no photos extra needed); the fit is the
built-in head's (its 100 identity modes, then DFFD), as `fapplayer fit --interactive` runs it.
Measured in the same run, each round dragging the chin's point (2.1) a different way:
- "fit": `Studio.fit` of the new points in Python, the work itself: the baseline;
- "influence and packing": what the server adds to a fit to answer the page (the influence of
  every measured point: Sibson coordinates of every shown vertex; the drag maps; packing);
- "release -> refit shown": from the page posting the same points to the page showing their
  fit (the server fits them again);
- "pointer move": what the page does for one move of a dragged point, in milliseconds: moving
  the head by the influences ("update"), redrawing the photo's markers ("markers") and drawing
  the three views ("draw", with a read-back so the software rasteriser has finished).
The machine is shared: the load average is printed with the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from fapplayer.web.headless import Chromium, find_chromium  # noqa: E402

SIZE = (1280, 760)
PROFILE = ("9.3", "9.15", "8.1", "2.2", "2.3", "8.2", "2.10", "2.1", "11.4")


def session(folder: Path, identity: bool):
    """A Studio on renders of the built-in head and its server."""
    from PIL import Image

    from fapplayer.fit import ict_identity_modes_100
    from fapplayer.fit.landmarks import mesh_table
    from fapplayer.fit.personalise import find_points, given_points
    from fapplayer.heads import default_face
    from fapplayer.render import Renderer
    from fapplayer.render.camera import project
    from fapplayer.fit.personalise import FitOutputs
    from fapplayer.web.studio import Studio, StudioServer

    face = default_face()
    images, given = {}, {}
    for view, shown in (("front", "front"), ("side", "profile")):
        with Renderer(face, (512, 512), view=shown) as renderer:
            images[view] = Image.fromarray(np.asarray(renderer.render())).convert("RGB")
            pose = renderer.camera_pose
        ids = [row.fp for row in mesh_table()] if view == "front" else list(PROFILE)
        pixels = project(np.array([face.feature_point(k) for k in ids]), pose, (512, 512))
        given[view] = given_points(dict(zip(ids, pixels)))
    photos = find_points(images["front"], images["side"], front_given=given["front"], side_given=given["side"])
    studio = Studio(face, photos, {"front": folder / "front.png", "side": folder / "side.png"},
                    FitOutputs.beside(folder / "me.glb", None, ["front", "side"]),
                    modes=ict_identity_modes_100() if identity else None)
    return studio, StudioServer(studio)


def main() -> int:
    """Print each figure per round, their medians, and the ratios to the fit."""
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--no-identity", action="store_true", help="DFFD alone (what the tests fit)")
    args = parser.parse_args()
    if find_chromium() is None:
        print("Chromium is not installed (Debian: apt-get install chromium)", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as folder:
        studio, server = session(Path(folder), not args.no_identity)
        server.start()
        rows = []
        try:
            with Chromium(SIZE) as browser:
                browser.open(server.url + f"?size={SIZE[0]}x{SIZE[1]}", ready="window.studio.ready")
                browser.evaluate("window.studio.settled()")
                for k in range(args.rounds):
                    points = studio.start_points()
                    points["front"]["2.1"][1] += 2.0 + k
                    studio.cache = None
                    t0 = time.perf_counter()
                    studio.fit(points)
                    fit = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    studio.preview(points, 10_000 + k)  # the fit is the session's newest: influence and packing
                    extra = time.perf_counter() - t0
                    move = browser.evaluate("""(() => {
                        const { preview, panels, state } = window.studioInternals;
                        const p = state.points.front['2.1'], g = preview.renderer.getContext(), px = new Uint8Array(4);
                        const out = { update: 0, markers: 0, draw: 0 }, n = 5;
                        for (let i = 0; i < n; i++) {
                            p[1] += 0.4;
                            let t = performance.now(); preview.update(); out.update += performance.now() - t;
                            t = performance.now(); panels.front.draw(); out.markers += performance.now() - t;
                            t = performance.now(); preview.draw();
                            g.readPixels(0, 0, 1, 1, g.RGBA, g.UNSIGNED_BYTE, px);
                            out.draw += performance.now() - t;
                        }
                        for (const key in out) out[key] /= n;
                        return out; })()""")
                    # the page posts the same points as the fit above, and the server fits them again
                    browser.evaluate(f"window.studioInternals.state.points = {json.dumps(points)}")
                    studio.cache = None
                    t0 = time.perf_counter()
                    browser.evaluate("window.studioInternals.requestFit()")
                    refit = time.perf_counter() - t0
                    rows.append((fit, extra, refit, move["update"], move["markers"], move["draw"]))
                    print(f"round {k + 1}: fit {fit:.2f} s, influence and packing {extra:.2f} s, release -> refit "
                          f"shown {refit:.2f} s; pointer move: update {move['update']:.1f} ms, markers "
                          f"{move['markers']:.1f} ms, draw {move['draw']:.0f} ms; load {os.getloadavg()[0]:.1f}",
                          flush=True)
        finally:
            server.shutdown()
            server.server_close()
    fit, extra, refit, update, markers, draw = (statistics.median(c) for c in zip(*rows))
    print(f"median: fit {fit:.2f} s; influence and packing {extra:.2f} s ({extra / fit:.2f}x the fit); release -> "
          f"refit shown {refit:.2f} s ({refit / fit:.2f}x the fit); pointer move {update + markers + draw:.0f} ms "
          f"(update {update:.1f}, markers {markers:.1f}, draw {draw:.0f}): "
          f"{1000 / (update + markers + draw):.1f} moves shown a second")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
