"""Personalisation from photos, measured: synthetic front and profile renders of random ICT
identities (100 modes, w ~ N(0, 1)), and real front photos.

    PYTHONPATH=src python benchmarks/bench_fit_photos.py [--identities 8] [--out DIR]

Needs the photos extra (ai-edge-litert). Prints:
1. per identity, the whole-head RMS (cm, all 26,719 vertices) against the true shape of
   - front + side photos, identity + DFFD (what `fapplayer fit --front F --side S` does),
   - the same photos, DFFD alone (no identity modes),
   - the front photo alone, identity + DFFD,
   each after the best similarity to the truth (a photo cannot tell a head's size: its scale is
   the prior's), and the largest change of shape (shape_change) of a skin triangle by DFFD;
2. for the real photos (skimage's astronaut, Debian facedetect's grace_hopper_512x512.jpg when
   found), the fitted head rendered front-on over the photo: the distance of the eye corners,
   nose tip and mouth corners from where the detector put them, as a share of the eye distance
   (outer corners).
Renders are 512x512 and written to --out (default: a temporary folder) for looking at.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from PIL import Image  # noqa: E402

from fapplayer.heads import default_face  # noqa: E402
from fapplayer.fit import ict_identity_modes_100, similarity  # noqa: E402
from fapplayer.fit.landmarks import front_points  # noqa: E402
from fapplayer.fit.photos import fit_photos  # noqa: E402
from fapplayer.fit.profile import side_points  # noqa: E402
from fapplayer.render import Renderer  # noqa: E402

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


def render(face, view: str):
    with Renderer(face, SIZE, view=view) as renderer:
        return Image.fromarray(renderer.render()), renderer.camera_pose


def synthetic(args, head, modes, out: Path) -> None:
    print("== synthetic front + profile renders, 100 modes, w ~ N(0, 1); RMS cm after a similarity")
    print("  seed   front+side   dffd-only   front-only   neutral   shape   t_fit")
    rows = []
    for seed in range(args.identities):
        w = np.random.default_rng(1000 + seed).standard_normal(100)
        truth = head.deformed({k: p.vertices + np.tensordot(w, modes[k], axes=1) for k, p in head.parts.items()})
        front_image, _ = render(truth, "front")
        side_image, _ = render(truth, "profile")
        front_image.save(out / f"identity{seed}_front.png")
        side_image.save(out / f"identity{seed}_side.png")
        front, _ = front_points(front_image)
        side, facing = side_points(side_image)
        t0 = time.perf_counter()
        both = fit_photos(head, front.points, side.points, modes=modes, facing=facing)
        t1 = time.perf_counter()
        plain = fit_photos(head, front.points, side.points, facing=facing)
        alone = fit_photos(head, front.points, None, modes=modes)
        row = (rms(both.face, truth), rms(plain.face, truth), rms(alone.face, truth), rms(head, truth),
               max(both.fit.shape_change, plain.fit.shape_change, alone.fit.shape_change))
        rows.append(row)
        print(f"  {seed:4d}   {row[0]:10.3f}   {row[1]:9.3f}   {row[2]:10.3f}   {row[3]:7.3f}   {row[4]:5.2f}   {t1 - t0:5.2f}")
    a = np.array(rows)
    print(f"  median {np.median(a[:, 0]):.3f} / {np.median(a[:, 1]):.3f} / {np.median(a[:, 2]):.3f} / "
          f"{np.median(a[:, 3]):.3f}; worst {a[:, 0].max():.3f} / {a[:, 1].max():.3f} / {a[:, 2].max():.3f}; "
          f"largest shape change {a[:, 4].max():.2f}")


def real(args, head, modes, out: Path) -> None:
    from skimage import data

    photos = {"astronaut": Image.fromarray(data.astronaut())}
    for path in GRACE + tuple(args.photo):
        if Path(path).exists():
            photos[Path(path).stem] = Image.open(path).convert("RGB")
    print("== real front photos: fitted head rendered front-on, distance from the detected point / eye distance")
    for name, image in photos.items():
        found, _ = front_points(image)
        fitted = fit_photos(head, found.points, None, modes=modes)
        # The head rendered by the photo's own projection: its points mapped through the pair.
        uv = fitted.pair.front(np.array([fitted.face.feature_point(k) for k in OVERLAY_POINTS]))
        seen = np.array([found.points[k] for k in OVERLAY_POINTS])
        eyes = np.linalg.norm(found.points["3.7"] - found.points["3.8"])
        error = np.linalg.norm(uv - seen, axis=1) / eyes
        print(f"  {name}: " + ", ".join(f"{k} {e * 100:.1f}%" for k, e in zip(OVERLAY_POINTS, error))
              + f"; worst {error.max() * 100:.1f}%")
        image.save(out / f"{name}.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--identities", type=int, default=8)
    parser.add_argument("--photo", action="append", default=[], help="another real front photo")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--skip-synthetic", action="store_true")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-fit-photos-"))
    out.mkdir(parents=True, exist_ok=True)
    head, modes = default_face(), ict_identity_modes_100()
    if not args.skip_synthetic:
        synthetic(args, head, modes, out)
    real(args, head, modes, out)
    print(f"pictures in {out}")


if __name__ == "__main__":
    main()
