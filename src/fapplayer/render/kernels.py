"""Per-frame vertex work in compiled loops (numba): smooth normals, lighting, interleaving.

One pass per part and frame, writing straight into the float32 buffer that is sent to the GPU:
numpy's version of the same arithmetic makes a dozen temporary arrays per frame and took about
35 ms for the built-in head's 30k vertices; these loops take about 2. They stay on one core on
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


@numba.njit(cache=True, nogil=True)
def shade_into(vertices, normals, vertex_index, origin, camera, directions, intensities, albedo,
               ambient_sky, ambient_ground, wrap, specular, shininess, encode, out, color_column):
    """Fill `out` (r, k) float32: columns 0-2 the render vertex positions minus `origin`,
    columns color_column..+2 the display colour of the lighting model in lighting.py.

    `encode` is the gamma curve tabulated on [0, 1] (pow() per channel was most of the time);
    the highlight uses Schlick's rational form of ndh**shininess for the same reason.
    """
    n_lights = directions.shape[0]
    steps = encode.shape[0] - 1
    for r in range(vertex_index.shape[0]):
        i = vertex_index[r]
        px, py, pz = vertices[i, 0], vertices[i, 1], vertices[i, 2]
        out[r, 0] = px - origin[0]
        out[r, 1] = py - origin[1]
        out[r, 2] = pz - origin[2]
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        cx, cy, cz = camera[0] - px, camera[1] - py, camera[2] - pz
        cl = math.sqrt(cx * cx + cy * cy + cz * cz) + 1e-30
        cx, cy, cz = cx / cl, cy / cl, cz / cl
        # Surfaces drawn two-sided are lit from the side the camera sees.
        if nx * cx + ny * cy + nz * cz < 0.0:
            nx, ny, nz = -nx, -ny, -nz
        light = ambient_ground + (ambient_sky - ambient_ground) * (0.5 + 0.5 * ny)
        spec = 0.0
        for j in range(n_lights):
            lx, ly, lz = directions[j, 0], directions[j, 1], directions[j, 2]
            ndl = nx * lx + ny * ly + nz * lz
            d = (ndl + wrap) / (1.0 + wrap)
            if d > 0.0:
                light += intensities[j] * d * d
            if specular > 0.0 and ndl > 0.0:
                hx, hy, hz = lx + cx, ly + cy, lz + cz
                hl = math.sqrt(hx * hx + hy * hy + hz * hz) + 1e-30
                ndh = (nx * hx + ny * hy + nz * hz) / hl
                if ndh > 0.0:
                    spec += intensities[j] * specular * ndh / (shininess - shininess * ndh + ndh)
        for ch in range(3):
            x = (light * albedo[ch] + spec) * steps
            if x >= steps:
                out[r, color_column + ch] = encode[steps]
            else:
                k = int(x)
                f = x - k
                out[r, color_column + ch] = encode[k] * (1.0 - f) + encode[k + 1] * f
    return out
