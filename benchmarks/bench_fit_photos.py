"""Personalisation from photos, measured: synthetic front and profile renders of random ICT
identities (100 modes, w ~ N(0, 1)), and real front photos.

    PYTHONPATH=src python benchmarks/bench_fit_photos.py [--identities 8] [--out DIR] [--photo FILE ...]

Needs the photos extra (ai-edge-litert). Prints:
Both run `fapplayer fit`'s own pipeline (fit.personalise: `find_points` on the photos, then
`personalise`), so the figures are the command's.

1. RENDERS: per identity (seeds 1000 on), the whole-head RMS (cm, all 27,314 vertices of every
   part, after the best similarity to the truth: a photo cannot tell a head's size) against the
   true shape of
   - front + side: what `fapplayer fit --front F --side S --head-outline` does (the renders
     show the whole head: a bald head on a plain background), identity + DFFD;
   - face only: the same photos, the side outline's face profile only (the default: hair hides
     the rest on a real person);
   - DFFD only: the same photos and outlines, no identity modes (the generic head's shape, DFFD
     moving its feature points);
   - front only: the front photo and its outline, identity + DFFD;
   - the neutral head itself;
   and the largest change of shape (fit.shape_change) a skin triangle takes from DFFD in them.
   The points are found on the renders by the detector (landmarks.py, profile.py), the
   outlines cut from them (profile.silhouette); the camera's focal length is the renderer's,
   given as `fit` takes it from a photo's EXIF.
2. REAL PHOTOS (front only: skimage's astronaut, and Debian facedetect's grace_hopper_512x512.jpg
   when found or given, read as `fit` reads them): the head fitted to the front photo and
   textured from it, RENDERED with the photo's camera; the face mesh run again on that render
   finds the eye corners, nose tip and mouth corners, and their distance from the photo's own,
   as a share of the eye distance (outer corners), is printed. Pictures (photo, render, the two
   blended with both sets of points) go to --out.
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from PIL import Image, ImageDraw  # noqa: E402

from fapplayer.fit import ict_identity_modes_100, similarity  # noqa: E402
from fapplayer.fit.landmarks import front_points  # noqa: E402
from fapplayer.fit.personalise import find_points, personalise, read_photo  # noqa: E402
from fapplayer.heads import default_face  # noqa: E402
from fapplayer.render import Renderer  # noqa: E402
from fapplayer.render.camera import FIELD_OF_VIEW, project  # noqa: E402

SIZE = (512, 512)
GRACE = ("/usr/share/doc/facedetect/examples/grace_hopper_512x512.jpg",)
OVERLAY_POINTS = ("3.7", "3.8", "3.11", "3.12", "9.3", "8.3", "8.4")


def vertices(face) -> np.ndarray:
    return np.concatenate([p.vertices for p in face.parts.values()])


def rms(fitted, truth) -> float:
    """Whole-head RMS after the best similarity of the fit onto the truth."""
    a, b = vertices(fitted), vertices(truth)
    s, r, t = similarity(a, b)
    return float(np.sqrt(np.mean(np.sum((s * a @ r.T + t - b) ** 2, axis=1))))


def render(face, view: str, camera=None, size=SIZE):
    with Renderer(face, size, view=view, camera=camera) as renderer:
        return Image.fromarray(renderer.render())


def synthetic(args, head, modes, out: Path) -> None:
    print("== RENDERS: front + profile of random identities, 100 modes, w ~ N(0, 1); whole-head RMS cm")
    print("  seed   front+side   face-only   dffd-only   front-only   neutral   shape   t_fit s")
    focal = SIZE[1] / 2 / math.tan(FIELD_OF_VIEW / 2)  # the renderer's lens, centred
    rows = []
    for seed in range(args.identities):
        w = np.random.default_rng(1000 + seed).standard_normal(100)
        truth = head.deformed({k: p.vertices + np.tensordot(w, modes[k], axes=1) for k, p in head.parts.items()})
        front_image, side_image = render(truth, "front"), render(truth, "profile")
        front_image.save(out / f"identity{seed}_front.png")
        side_image.save(out / f"identity{seed}_side.png")
        photos = find_points(front_image, side_image, focal=focal)
        t0 = time.perf_counter()
        both = personalise(photos, modes=modes, head_outline=True, texture=False).fit
        t1 = time.perf_counter()
        face = personalise(photos, modes=modes, texture=False).fit
        plain = personalise(photos, identity=False, head_outline=True, texture=False).fit
        alone = personalise(find_points(front_image, focal=focal), modes=modes, head_outline=True, texture=False).fit
        fits = (both, face, plain, alone)
        row = [rms(f.face, truth) for f in fits] + [rms(head, truth), max(f.fit.shape_change for f in fits)]
        rows.append(row)
        print(f"  {seed:4d}   {row[0]:10.3f}   {row[1]:9.3f}   {row[2]:9.3f}   {row[3]:10.3f}   {row[4]:7.3f}   "
              f"{row[5]:5.2f}   {t1 - t0:5.1f}", flush=True)
    a = np.array(rows)
    print("  median " + " / ".join(f"{np.median(a[:, i]):.3f}" for i in range(5)) + "; worst "
          + " / ".join(f"{a[:, i].max():.3f}" for i in range(4)) + f"; largest shape change {a[:, 5].max():.2f}")


def listing(error) -> str:
    return ", ".join(f"{k} {e * 100:.1f}%" for k, e in zip(OVERLAY_POINTS, error)) + f"; worst {error.max() * 100:.1f}%"


def mark(draw, points, colour, r=3):
    for u, v in points:
        draw.ellipse((u - r, v - r, u + r, v + r), outline=colour, width=1)


def real(args, modes, out: Path) -> None:
    from skimage import data

    from fapplayer.files import check_outputs

    photos, given = {"astronaut": Image.fromarray(data.astronaut())}, {}
    for path in (*GRACE, *args.photo):
        if Path(path).exists() and Path(path).stem not in photos:
            photos[Path(path).stem] = read_photo(path)
            given[f"--photo ({Path(path).name})"] = path
    # The pictures written for each photo must not replace a photo given (--out its own folder).
    check_outputs({f"--out ({name}{suffix}.png)": out / f"{name}{suffix}.png" for name in photos
                   for suffix in ("", "_render", "_overlay", "_render_textured")}, given)
    print("== REAL PHOTOS: the fitted head rendered with the photo's camera; points found on the render "
          "against the photo's, share of the eye distance")
    for name, image in photos.items():
        person = personalise(find_points(image), modes=modes)
        found, camera, fitted, textured = person.photos.front, person.photos.front_camera, person.fit, person.face
        pose = fitted.pair.front_camera_pose(image.size[1])
        shown = {}
        for look, face in (("albedo", fitted.face), ("photo", textured)):
            picture = render(face, "front", pose, image.size)
            again, _ = front_points(picture)
            shown[look] = (picture, again)
        eyes = np.linalg.norm(found.points["3.7"] - found.points["3.12"])
        drawn = project(np.array([fitted.face.feature_point(k) for k in OVERLAY_POINTS]), pose[0], image.size, pose[1])
        error = np.linalg.norm(drawn - np.array([found.points[k] for k in OVERLAY_POINTS]), axis=1) / eyes
        print(f"  {name} (the head's points where the render draws them): "
              + listing(error))
        for look, (picture, again) in shown.items():
            error = np.array([np.linalg.norm(again.points[k] - found.points[k]) for k in OVERLAY_POINTS]) / eyes
            print(f"  {name} (found on the render, {look} texture): " + listing(error)
                  + f"  (focal {camera.focal:.0f} px, {image.size[0]}x{image.size[1]})")
        picture, again = shown["albedo"]
        image.save(out / f"{name}.png")
        picture.save(out / f"{name}_render.png")
        blend = Image.blend(image, picture, 0.5)
        draw = ImageDraw.Draw(blend)
        mark(draw, [found.points[k] for k in OVERLAY_POINTS], (0, 255, 0))
        mark(draw, [again.points[k] for k in OVERLAY_POINTS], (255, 0, 0), 2)
        blend.save(out / f"{name}_overlay.png")
        shown["photo"][0].save(out / f"{name}_render_textured.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--identities", type=int, default=8)
    parser.add_argument("--photo", action="append", default=[], help="another real front photo")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--skip-real", action="store_true")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-fit-photos-"))
    out.mkdir(parents=True, exist_ok=True)
    head, modes = default_face(), ict_identity_modes_100()
    if not args.skip_synthetic:
        synthetic(args, head, modes, out)
    if not args.skip_real:
        real(args, modes, out)
    print(f"pictures in {out}")


if __name__ == "__main__":
    from fapplayer.errors import FapplayerError

    try:
        main()
    except FapplayerError as exc:
        sys.exit(f"error: {exc.user_message()}")
