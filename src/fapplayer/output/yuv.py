"""RGB pictures -> the planar 4:2:0 YUV that H.264 codes (ITU-R BT.601 matrix, limited range).

The mp4 writer converts in its own thread and sends ffmpeg YUV: ffmpeg's own conversion of
piped rgb24 cost more than the x264 encode itself (measured at 640x480 with the bundled ffmpeg:
3.2 ms of CPU a frame for rgb24 in, 1.6 for yuv420p in, against 0.5 ms for this loop), and
half the bytes go through the pipe. The loop reads any strides, so the renderer's picture (a
flipped view of the RGBA read-back) is converted without being copied first.
"""
from __future__ import annotations

import numba
import numpy as np

#: The planes' colour description, for the stream: without it players guess from the size (BT.601
#: for SD, BT.709 above), and these planes are BT.601 at every size.
COLOR_TAGS = ["-colorspace", "smpte170m", "-color_primaries", "smpte170m", "-color_trc", "smpte170m",
              "-color_range", "tv"]


@numba.njit(cache=True, nogil=True)
def _rgb_to_yuv420(rgb, y, u, v):
    """Fill the planes y (h, w), u and v (h/2, w/2) from rgb (h, w, >= 3) uint8.

    8-bit fixed point with rounding: Y in 16..235, Cb and Cr in 16..240, each chroma sample
    from the mean of its 2x2 pixels (centred siting).
    """
    for r in range(u.shape[0]):
        for c in range(u.shape[1]):
            sr = 0
            sg = 0
            sb = 0
            for dr in range(2):
                row = 2 * r + dr
                for dc in range(2):
                    col = 2 * c + dc
                    red = np.int32(rgb[row, col, 0])
                    green = np.int32(rgb[row, col, 1])
                    blue = np.int32(rgb[row, col, 2])
                    y[row, col] = (66 * red + 129 * green + 25 * blue + 4224) >> 8  # + 16.5 * 256
                    sr += red
                    sg += green
                    sb += blue
            # Sums of four pixels: two more bits, so >> 10, and 128.5 * 1024 added.
            u[r, c] = (-38 * sr - 74 * sg + 112 * sb + 131584) >> 10
            v[r, c] = (112 * sr - 94 * sg - 18 * sb + 131584) >> 10


class Yuv420:
    """A reusable yuv420p frame buffer (Y, then Cb, then Cr planes) of one even picture size."""

    def __init__(self, size: tuple[int, int]):
        width, height = int(size[0]), int(size[1])
        if width % 2 or height % 2 or width < 2 or height < 2:
            raise ValueError(f"4:2:0 needs an even width and height, got {width}x{height}")
        self.size = (width, height)
        luma, chroma = width * height, (width // 2) * (height // 2)
        self.buffer = np.empty(luma + 2 * chroma, dtype=np.uint8)
        self.y = self.buffer[:luma].reshape(height, width)
        self.u = self.buffer[luma:luma + chroma].reshape(height // 2, width // 2)
        self.v = self.buffer[luma + chroma:].reshape(height // 2, width // 2)

    def convert(self, rgb: np.ndarray) -> np.ndarray:
        """Convert an (h, w, 3 or 4) uint8 picture (any strides) into the buffer; returns the buffer."""
        width, height = self.size
        if rgb.shape[:2] != (height, width) or rgb.ndim != 3 or rgb.shape[2] < 3 or rgb.dtype != np.uint8:
            raise ValueError(f"expected a {height}x{width}x3 uint8 picture, got {rgb.shape} {rgb.dtype}")
        _rgb_to_yuv420(rgb, self.y, self.u, self.v)
        return self.buffer
