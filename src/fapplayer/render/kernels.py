"""Per-frame work in compiled loops (numba): smooth normals, lighting, interleaving, and the
shrinking of a supersampled drawing into the picture (2:1 and 3:2).

A few passes per part and frame, the last writing straight into the float32 buffer sent to the GPU:
numpy's version of the same arithmetic makes a dozen temporary arrays per frame and took about
35 ms for the built-in head's 30k vertices; these loops take about 1. They stay on one core on
purpose: numba's OpenMP threads spin after a parallel loop and then fight the software
rasteriser's threads for the CPU (measured: 3x slower frames).
"""
from __future__ import annotations

import math

import numba
import numpy as np


def vertex_faces(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR adjacency vertex -> incident triangles: (pointer (n+1,), triangle indices)."""
    flat = np.asarray(faces, dtype=np.int64).ravel()
    order = np.argsort(flat, kind="stable")
    pointer = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n_vertices), out=pointer[1:])
    return pointer, order // 3


@numba.njit(cache=True, nogil=True)
def vertex_normals(vertices, faces, pointer, incident, face_normals, out):
    """Area-weighted unit vertex normals into `out` (n, 3); isolated vertices get +z.

    Two gather passes: triangle normals, then each vertex's sum over its triangles from the CSR
    adjacency `pointer`/`incident` (a fixed order of summation: deterministic).
    """
    for t in range(faces.shape[0]):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        ux = vertices[b, 0] - vertices[a, 0]
        uy = vertices[b, 1] - vertices[a, 1]
        uz = vertices[b, 2] - vertices[a, 2]
        vx = vertices[c, 0] - vertices[a, 0]
        vy = vertices[c, 1] - vertices[a, 1]
        vz = vertices[c, 2] - vertices[a, 2]
        # The cross product's length is twice the triangle's area: big triangles weigh more.
        face_normals[t, 0] = uy * vz - uz * vy
        face_normals[t, 1] = uz * vx - ux * vz
        face_normals[t, 2] = ux * vy - uy * vx
    for i in range(out.shape[0]):
        nx = ny = nz = 0.0
        for k in range(pointer[i], pointer[i + 1]):
            t = incident[k]
            nx += face_normals[t, 0]
            ny += face_normals[t, 1]
            nz += face_normals[t, 2]
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        if length < 1e-300:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 1.0
        else:
            out[i, 0], out[i, 1], out[i, 2] = nx / length, ny / length, nz / length
    return out


# error_model="numpy": a division by zero gives inf instead of raising, so that LLVM can turn
# the loops over vertices into vector instructions (the checked division stays scalar; measured:
# 1.0 ms a frame for the built-in head's skin in one per-vertex loop, 0.47 in these passes).
@numba.njit(cache=True, nogil=True, error_model="numpy")
def light_vertices(vertices, normals, camera, directions, intensities, ambient_sky, ambient_ground, wrap,
                   specular, shininess, scratch):
    """The lighting model of lighting.py per vertex: scratch[6] the diffuse light, scratch[7] the highlight.

    `scratch` (8, n) float64; its rows 0-5 keep the camera-side unit normal and the unit vector
    to the camera. One pass per light over contiguous rows, so that each loop is vectorised.
    """
    nx_, ny_, nz_ = scratch[0], scratch[1], scratch[2]
    cx_, cy_, cz_ = scratch[3], scratch[4], scratch[5]
    light_, spec_ = scratch[6], scratch[7]
    for i in range(vertices.shape[0]):
        cx = camera[0] - vertices[i, 0]
        cy = camera[1] - vertices[i, 1]
        cz = camera[2] - vertices[i, 2]
        inverse = 1.0 / (math.sqrt(cx * cx + cy * cy + cz * cz) + 1e-30)
        cx, cy, cz = cx * inverse, cy * inverse, cz * inverse
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        # Surfaces drawn two-sided are lit from the side the camera sees.
        side = 1.0 if nx * cx + ny * cy + nz * cz >= 0.0 else -1.0
        nx_[i], ny_[i], nz_[i] = nx * side, ny * side, nz * side
        cx_[i], cy_[i], cz_[i] = cx, cy, cz
        light_[i] = ambient_ground + (ambient_sky - ambient_ground) * (0.5 + 0.5 * ny * side)
        spec_[i] = 0.0
    for j in range(directions.shape[0]):
        lx, ly, lz = directions[j, 0], directions[j, 1], directions[j, 2]
        intensity = intensities[j]
        for i in range(light_.shape[0]):
            d = (nx_[i] * lx + ny_[i] * ly + nz_[i] * lz + wrap) / (1.0 + wrap)
            light_[i] += intensity * d * d if d > 0.0 else 0.0
        if specular > 0.0:
            for i in range(spec_.shape[0]):
                ndl = nx_[i] * lx + ny_[i] * ly + nz_[i] * lz
                hx, hy, hz = lx + cx_[i], ly + cy_[i], lz + cz_[i]
                hl = math.sqrt(hx * hx + hy * hy + hz * hz) + 1e-30
                a = nx_[i] * hx + ny_[i] * hy + nz_[i] * hz  # ndh = a / hl
                # Schlick's rational ndh / (s - s ndh + ndh) for ndh**s (pow() is slow), one division.
                term = intensity * specular * a / (shininess * hl - shininess * a + a)
                spec_[i] += term if (ndl > 0.0 and a > 0.0) else 0.0
    return scratch


@numba.njit(cache=True, nogil=True)
def interleave(vertices, scratch, vertex_index, origin, albedo, encode, out, color_column):
    """Fill `out` (r, k) float32: columns 0-2 the render vertex positions minus `origin`,
    columns color_column..+2 the display colour from the light and highlight of `light_vertices`.

    `encode` is the gamma curve tabulated on [0, 1] (pow() per channel was most of the time).
    """
    light_, spec_ = scratch[6], scratch[7]
    steps = encode.shape[0] - 1
    for r in range(vertex_index.shape[0]):
        i = vertex_index[r]
        out[r, 0] = vertices[i, 0] - origin[0]
        out[r, 1] = vertices[i, 1] - origin[1]
        out[r, 2] = vertices[i, 2] - origin[2]
        for ch in range(3):
            x = (light_[i] * albedo[ch] + spec_[i]) * steps
            if x >= steps:
                out[r, color_column + ch] = encode[steps]
            else:
                k = int(x)
                f = x - k
                out[r, color_column + ch] = encode[k] * (1.0 - f) + encode[k + 1] * f
    return out


@numba.njit(cache=True, nogil=True)
def shrink_half(drawing, out):
    """Each pixel of `out` (h, w) the rounded mean, channel by channel, of its 2x2 block of `drawing` (2h, 2w).

    Pixels are four 8-bit channels packed in a uint32 (an RGBA image viewed as uint32): the
    channels are summed two at a time in 16-bit lanes (4 x 255 + 2 fits), so the loop over
    pixels vectorises: 0.23 ms for a 1280x960 drawing, against 2.3 ms channel by channel.
    """
    even = numba.uint32(0x00FF00FF)
    for y in range(out.shape[0]):
        top, bottom = drawing[2 * y], drawing[2 * y + 1]
        for x in range(out.shape[1]):
            a, b, c, d = top[2 * x], top[2 * x + 1], bottom[2 * x], bottom[2 * x + 1]
            low = (a & even) + (b & even) + (c & even) + (d & even) + numba.uint32(0x00020002)
            high = ((a >> 8) & even) + ((b >> 8) & even) + ((c >> 8) & even) + ((d >> 8) & even) + numba.uint32(0x00020002)
            out[y, x] = ((low >> 2) & even) | (((high >> 2) & even) << 8)
    return out


@numba.njit(cache=True, nogil=True)
def shrink_two_thirds(drawing, out):
    """`out` (2h, 2w, 3) uint8 RGB the area mean of `drawing` (3h, 3w, >= 3) uint8, rows turned over.

    `drawing` is read back from GL, bottom row first; `out` is the picture, top row first. An
    output pixel covers 1.5 drawing pixels along each axis, the whole of one and half of the
    next: weights 2/3 and 1/3, so 4, 2, 2 and 1 ninths in a 2x2 footprint. The rounded division
    by 9 is a multiply and shift: (v * 7282 + 32768) >> 16 equals (v + 4) // 9 for every sum up
    to 9 x 255 (tested). Writing three channels into a contiguous picture, turned over here,
    took 40 % off this loop against four into a bottom-first one, and a third off the YUV
    conversion that reads it (output/yuv.py), at 640x480.
    """
    scale, half, shift = numba.uint32(7282), numba.uint32(32768), numba.uint32(16)
    rows = out.shape[0]
    for y in range(rows // 2):
        a, b, c = drawing[3 * y], drawing[3 * y + 1], drawing[3 * y + 2]
        top, bottom = out[rows - 1 - 2 * y], out[rows - 2 - 2 * y]  # drawing rows 3y.. are picture rows from the end
        for x in range(out.shape[1] // 2):
            for ch in range(3):
                # Each column of the block, its three rows weighted 2:1:0 (upper) and 0:1:2 (lower).
                al, am, ar = numba.uint32(a[3 * x, ch]), numba.uint32(a[3 * x + 1, ch]), numba.uint32(a[3 * x + 2, ch])
                bl, bm, br = numba.uint32(b[3 * x, ch]), numba.uint32(b[3 * x + 1, ch]), numba.uint32(b[3 * x + 2, ch])
                cl, cm, cr = numba.uint32(c[3 * x, ch]), numba.uint32(c[3 * x + 1, ch]), numba.uint32(c[3 * x + 2, ch])
                ul, um, ur = al + al + bl, am + am + bm, ar + ar + br
                dl, dm, dr = bl + cl + cl, bm + cm + cm, br + cr + cr
                top[2 * x, ch] = ((ul + ul + um) * scale + half) >> shift
                top[2 * x + 1, ch] = ((um + ur + ur) * scale + half) >> shift
                bottom[2 * x, ch] = ((dl + dl + dm) * scale + half) >> shift
                bottom[2 * x + 1, ch] = ((dm + dr + dr) * scale + half) >> shift
    return out
