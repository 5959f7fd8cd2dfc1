"""Build ICT's identity modes 30-99 for the fit (src/fapplayer/fit/data/ict_identity_modes_30_100.npz).

    python tools/make_identity_modes.py [../shared/faces/ict]

ICT-FaceKit (MIT, src/fapplayer/face/data/ICT-FaceKit-LICENSE.txt) has 100 identity modes; the
head's package already ships the first 30 (face/data/ict_identity_modes_30.npz, float16). The
other 70 carry 3.3 % of the variance and are small (RMS displacement 0.024 cm down to 0.006 cm),
so they are stored as int8 with one scale per mode and axis (|mode| max / 127): at most 6 um off
the float16 originals, and 3.7 MB instead of 9.5 MB.
  modes  (70, 26719, 3) int8, ICT's vertex numbering
  scale  (70, 1, 3) float32 cm: a mode is modes * scale
The output is written to a temporary name, then renamed.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "src" / "fapplayer" / "fit" / "data"
sys.path.insert(0, str(HERE.parent / "src"))

from fapplayer.files import atomic_path  # noqa: E402

FIRST = 30  # modes the head's package already holds


def main() -> None:
    source = Path(sys.argv[1] if len(sys.argv) > 1 else HERE.parent.parent / "shared" / "faces" / "ict")
    with np.load(source / "identity_modes_100.npz") as d:
        modes = d["modes"][FIRST:].astype(np.float32)
    scale = np.abs(modes).max(axis=1, keepdims=True) / 127.0
    scale[scale == 0] = 1.0
    quantised = np.round(modes / scale).astype(np.int8)
    error = float(np.abs(quantised * scale - modes).max())
    out = DATA / f"ict_identity_modes_{FIRST}_{FIRST + len(modes)}.npz"
    with atomic_path(out) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, modes=quantised, scale=scale.astype(np.float32))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB): modes {FIRST}-{FIRST + len(modes) - 1}, "
          f"int8, at most {error * 1e4:.1f} um off")


if __name__ == "__main__":
    main()
