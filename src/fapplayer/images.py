"""Pictures in and out: the one image reader (bounded before decoding) and the PNG writer.

Every picture fapplayer reads (textures, photos, images to compare) comes through `open_image`,
so each is refused the same way when it is missing, unreadable or too large to decode, before
its pixels are decoded; every PNG it writes goes through `save_png` (atomic, files.py).
"""
from __future__ import annotations

import os
from pathlib import Path

from .errors import FapplayerError
from .files import atomic_path, check_writable

MAX_PIXELS = 8192 * 8192  # the largest picture fapplayer renders or reads; beyond, refused before decoding


def open_image(path: str | os.PathLike, what: str = "image", error: type[FapplayerError] = FapplayerError, *,
               header_only: bool = False):
    """The image at `path`, fully read (a PIL image in the file's own mode), or one `error` line.

    `what` names the file to the user ("texture 'skin.png'", "photo"). A file that is not a
    regular file, cannot be decoded or holds more than MAX_PIXELS is refused. `header_only`:
    only check it (its size from its header), for an image another library decodes; None.
    """
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    if not p.exists():
        raise error(f"{what} not found", p)
    if not p.is_file():
        raise error(f"{what} is not a regular file", p)
    try:
        with Image.open(p) as im:  # reads the header only: the size is known before decoding
            if im.width * im.height > MAX_PIXELS:
                raise error(f"{what} too large: {im.width}x{im.height} pixels (at most {MAX_PIXELS:,})", p)
            if header_only:
                return None
            im.load()
            image = im.copy()
            image.format = im.format  # copy() drops it; readers still ask which format the file was
            return image
    except Image.DecompressionBombError as exc:  # Pillow's own limit, met while opening
        import re

        found = re.search(r"\((\d+) pixels\)", str(exc))
        size = f"{int(found.group(1)):,} pixels" if found else "more pixels than Pillow decodes"
        raise error(f"{what} too large: {size} (at most {MAX_PIXELS:,})", p) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise error(f"{what} cannot be read ({exc})", p) from None


def save_png(image, path: str | os.PathLike) -> Path:
    """Write an RGB(A) array to `path` as PNG through a partial name (nothing half-written on failure)."""
    import numpy as np
    from PIL import Image

    p = Path(path)
    check_writable(p)
    with atomic_path(p) as tmp:
        Image.fromarray(np.ascontiguousarray(image)).save(tmp, format="PNG")
    return p
