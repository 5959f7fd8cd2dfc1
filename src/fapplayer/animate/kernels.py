"""Per-frame loops over vertex subsets, compiled (numba, nogil: the pose thread runs beside the
renderer). Each works in place on the Animator's buffer; the subsets and shares are set up once."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def turn_share(buf, idx, share, pivot, axis, angle, shift):
    """buf[idx[i]] turned about the line (pivot, unit axis) by share[i] x angle and moved by
    share[i] x shift (Rodrigues' formula per vertex): a rotational blend."""
    ax, ay, az = axis[0], axis[1], axis[2]
    for i in range(idx.shape[0]):
        k = idx[i]
        w = share[i]
        rx, ry, rz = buf[k, 0] - pivot[0], buf[k, 1] - pivot[1], buf[k, 2] - pivot[2]
        a = w * angle
        c, s = np.cos(a), np.sin(a)
        d = (rx * ax + ry * ay + rz * az) * (1.0 - c)
        buf[k, 0] = pivot[0] + rx * c + (ay * rz - az * ry) * s + d * ax + w * shift[0]
        buf[k, 1] = pivot[1] + ry * c + (az * rx - ax * rz) * s + d * ay + w * shift[1]
        buf[k, 2] = pivot[2] + rz * c + (ax * ry - ay * rx) * s + d * az + w * shift[2]


@njit(cache=True, nogil=True)
def affine(buf, r, t):
    """buf[i] = r @ buf[i] + t for every row, in place."""
    for k in range(buf.shape[0]):
        x, y, z = buf[k, 0], buf[k, 1], buf[k, 2]
        buf[k, 0] = r[0, 0] * x + r[0, 1] * y + r[0, 2] * z + t[0]
        buf[k, 1] = r[1, 0] * x + r[1, 1] * y + r[1, 2] * z + t[1]
        buf[k, 2] = r[2, 0] * x + r[2, 1] * y + r[2, 2] * z + t[2]


@njit(cache=True, nogil=True)
def slide_on_circle(buf, idx, share, rho, depth, centre, min_depth):
    """Lid vertices slide round the eyeball's horizontal axis: each keeps its distance rho from
    it, its depth following its height (clipped so the depth stays >= min_depth x rho)."""
    limit = np.sqrt(1.0 - min_depth * min_depth)
    for i in range(idx.shape[0]):
        k = idx[i]
        h = abs(buf[k, 1] - centre[1])
        top = rho[i] * limit
        if h > top:
            h = top
        change = np.sqrt(rho[i] * rho[i] - h * h) - depth[i]
        if change != 0.0:
            buf[k, 2] += share[i] * change


@njit(cache=True, nogil=True)
def out_of_ball(buf, idx, keep, centre):
    """Vertices closer to centre than keep[i] come forward (z) onto that sphere, x and y kept."""
    for i in range(idx.shape[0]):
        k = idx[i]
        dx, dy, dz = buf[k, 0] - centre[0], buf[k, 1] - centre[1], buf[k, 2] - centre[2]
        r2 = dx * dx + dy * dy + dz * dz
        kk = keep[i] * (1.0 - 1e-9)
        if r2 < kk * kk:
            rest = keep[i] * keep[i] - dx * dx - dy * dy
            depth = np.sqrt(rest) if rest > 0.0 else 0.0
            if depth > dz:
                buf[k, 2] = centre[2] + depth


@njit(cache=True, nogil=True)
def ride_lid(buf, anchor, anchor_rest, offset, neutral, centre, out):
    """Lash vertices into `out` (n, 3): each rides the buffer vertex anchor[i], at its rest
    `offset` from it turned about the eyeball's horizontal axis (through `centre`, along x) by
    the angle the anchor went round that axis; a lash whose anchor has not moved stays at its
    `neutral` place, bit-exact."""
    for i in range(anchor.shape[0]):
        k = anchor[i]
        x, y, z = buf[k, 0], buf[k, 1], buf[k, 2]
        if x == anchor_rest[i, 0] and y == anchor_rest[i, 1] and z == anchor_rest[i, 2]:
            out[i, 0], out[i, 1], out[i, 2] = neutral[i, 0], neutral[i, 1], neutral[i, 2]
            continue
        ay, az = anchor_rest[i, 1] - centre[1], anchor_rest[i, 2] - centre[2]
        by, bz = y - centre[1], z - centre[2]
        dot = ay * by + az * bz
        cross = ay * bz - az * by
        norm = np.sqrt(dot * dot + cross * cross)  # |a| |b| in the plane across the axis
        c, s = 1.0, 0.0
        if norm > 1e-12:
            c, s = dot / norm, cross / norm
        out[i, 0] = x + offset[i, 0]
        out[i, 1] = y + c * offset[i, 1] - s * offset[i, 2]
        out[i, 2] = z + s * offset[i, 1] + c * offset[i, 2]
