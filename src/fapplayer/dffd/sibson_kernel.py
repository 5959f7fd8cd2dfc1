"""The compiled core of exact 3D Sibson coordinates: point location and the stolen-volume sums.

sibson.py states the method and the terms summed here; this module is only their numba form.
"""
from __future__ import annotations

import numpy as np
from numba import njit

# Relative tolerances of the kernel (fractions of the controls' bounding-box diagonal, or of a
# determinant's magnitude); sibson.py explains them.
DELTA_TOL = 1e-12
HULL_TOL = 1e-10
INSPHERE_TOL = 1e-12


@njit(cache=True)
def _det3(a0, a1, a2, b0, b1, b2, c0, c1, c2):
    return a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)


@njit(cache=True)
def _boundary_face(q, qq, R, sa, sb, sc, cx0, cx1, cx2):
    """Terms of a cavity boundary face (a, b, c) whose cavity tetrahedron has circumcentre c_T.

    g = circumcentre of (x, a, b, c), a vertex of V(x); the old Voronoi edge c_T -> g, and for each
    face edge (u, v) half of the Voronoi edge of V(x) dual to (x, u, v): g -> z_uv, where z_uv is
    the circumcentre of (x, u, v) = alpha q_u + beta q_v, so its term needs det(q_u, q_v, g) only.
    """
    a0, a1, a2 = q[sa, 0], q[sa, 1], q[sa, 2]
    b0, b1, b2 = q[sb, 0], q[sb, 1], q[sb, 2]
    c0, c1, c2 = q[sc, 0], q[sc, 1], q[sc, 2]
    na, nb, nc = qq[sa], qq[sb], qq[sc]
    bc0, bc1, bc2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0
    ca0, ca1, ca2 = c1 * a2 - c2 * a1, c2 * a0 - c0 * a2, c0 * a1 - c1 * a0
    ab0, ab1, ab2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    den = 2.0 * (a0 * bc0 + a1 * bc1 + a2 * bc2)
    g0 = (na * bc0 + nb * ca0 + nc * ab0) / den
    g1 = (na * bc1 + nb * ca1 + nc * ab1) / den
    g2 = (na * bc2 + nb * ca2 + nc * ab2) / den
    # Edge (a, b)
    d = (g0 * ab0 + g1 * ab1 + g2 * ab2) / (24.0 * (ab0 * ab0 + ab1 * ab1 + ab2 * ab2))
    uv = a0 * b0 + a1 * b1 + a2 * b2
    R[sa] -= nb * (na - uv) * d
    R[sb] -= na * (nb - uv) * d
    # Edge (b, c)
    d = (g0 * bc0 + g1 * bc1 + g2 * bc2) / (24.0 * (bc0 * bc0 + bc1 * bc1 + bc2 * bc2))
    uv = b0 * c0 + b1 * c1 + b2 * c2
    R[sb] -= nc * (nb - uv) * d
    R[sc] -= nb * (nc - uv) * d
    # Edge (c, a)
    d = (g0 * ca0 + g1 * ca1 + g2 * ca2) / (24.0 * (ca0 * ca0 + ca1 * ca1 + ca2 * ca2))
    uv = c0 * a0 + c1 * a1 + c2 * a2
    R[sc] -= na * (nc - uv) * d
    R[sa] -= nc * (na - uv) * d
    _face_term(q, R, sa, sb, sc, (cx1 * g2 - cx2 * g1) / 6.0, (cx2 * g0 - cx0 * g2) / 6.0,
               (cx0 * g1 - cx1 * g0) / 6.0)


@njit(cache=True)
def _face_term(q, R, sa, sb, sc, s0, s1, s2):
    """Old Voronoi edge piece (cross product s = u x w / 6) added to the three face vertices."""
    a0, a1, a2 = q[sa, 0], q[sa, 1], q[sa, 2]
    b0, b1, b2 = q[sb, 0], q[sb, 1], q[sb, 2]
    c0, c1, c2 = q[sc, 0], q[sc, 1], q[sc, 2]
    R[sa] += 0.5 * ((c0 - b0) * s0 + (c1 - b1) * s1 + (c2 - b2) * s2)
    R[sb] += 0.5 * ((a0 - c0) * s0 + (a1 - c1) * s1 + (a2 - c2) * s2)
    R[sc] += 0.5 * ((b0 - a0) * s0 + (b1 - a1) * s1 + (b2 - a2) * s2)


# Face opposite vertex k, ordered so that vertex k lies on its positive side (inward orientation).
FACES = np.array([[1, 3, 2], [0, 2, 3], [0, 3, 1], [0, 1, 2]], dtype=np.int64)


@njit(cache=True)
def _outside_face(P, S, faces, t, k, x0, x1, x2, tol2):
    """Squared distance of x beyond face k of t (0 when on its inner side or within tolerance)."""
    a, b, c = S[t, faces[k, 0]], S[t, faces[k, 1]], S[t, faces[k, 2]]
    u0, u1, u2 = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    v0, v1, v2 = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
    o = n0 * (x0 - P[a, 0]) + n1 * (x1 - P[a, 1]) + n2 * (x2 - P[a, 2])
    nn = n0 * n0 + n1 * n1 + n2 * n2
    # o / |n| is the signed distance of x to the face plane, positive towards the inside.
    if o < 0.0 and o * o > tol2 * nn:
        return o * o / nn
    return 0.0


@njit(cache=True)
def _locate(P, S, N, faces, x0, x1, x2, t, scale):
    """A tetrahedron containing x (within 1e-12 of the size), walking from t; -1 if outside."""
    nt = S.shape[0]
    tol2 = (1e-12 * scale) ** 2
    for _ in range(4 * nt + 8):
        worst = 0.0
        exit_k = -1
        for k in range(4):
            score = _outside_face(P, S, faces, t, k, x0, x1, x2, tol2)
            if score > worst:
                worst = score
                exit_k = k
        if exit_k < 0:
            return t
        t = N[t, exit_k]
        if t < 0:
            return -1
    # No progress (a cycle through flat tetrahedra): test every tetrahedron.
    for t in range(nt):
        inside = True
        for k in range(4):
            if _outside_face(P, S, faces, t, k, x0, x1, x2, tol2) > 0.0:
                inside = False
                break
        if inside:
            return t
    return -1


# Serial and GIL-free: Triangulation runs it on chunks from a few Python threads. numba's own
# parallel loops (OpenMP) keep idle threads spinning, which on a shared 2-core machine made even a
# one-point call take tens of milliseconds.
@njit(cache=True, nogil=True)
def sibson_kernel(P, S, N, C, R2, cluster, cptr, cmem, E, X, scale, width, faces,
                  idx, wts, cnt, status):
    """Sibson coordinates of every row of X; status 0 ok, 1 outside, 2 too many, 3 failed.

    R2: squared circumradius where the quick in-sphere test is safe, 0 where only the determinant
    test is, -1 for flat tetrahedra. cluster, cptr, cmem: each tetrahedron's cospherical cluster
    and the clusters' members (CSR).

    One function of about 190 lines, past the house's 120 on purpose: numba compiles it to one
    loop whose scratch arrays (marks, the cavity, the stolen volumes) stay in registers and
    cache across a query's steps; split into calls, each would pass and re-check them per point.
    """
    last = 0
    n = X.shape[0]
    nt = S.shape[0]
    m = P.shape[0]
    hull_tol = HULL_TOL * scale
    delta_tol2 = (DELTA_TOL * scale) ** 2
    tmark = np.full(nt, -1, np.int64)
    tin = np.full(nt, -1, np.int64)
    vmark = np.full(m, -1, np.int64)
    vslot = np.zeros(m, np.int64)
    cav = np.empty(nt, np.int64)
    verts = np.empty(m, np.int64)
    q = np.empty((m, 3))
    qq = np.empty(m)
    R = np.empty(m)
    for i in range(n):
        x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
        cnt[i] = 0
        hd = np.inf
        for f in range(E.shape[0]):
            d = -(E[f, 0] * x0 + E[f, 1] * x1 + E[f, 2] * x2 + E[f, 3])
            if d < hd:
                hd = d
        if hd <= hull_tol:
            status[i] = 1
            continue
        t0 = _locate(P, S, N, faces, x0, x1, x2, last, scale)
        if t0 < 0:
            status[i] = 1
            continue
        last = t0
        # Bowyer-Watson cavity by breadth-first walk over face neighbours.
        # A cospherical cluster (see triangulate) joins or stays out as a whole.
        ncav = 0
        for p in range(cptr[cluster[t0]], cptr[cluster[t0] + 1]):
            u = cmem[p]
            tmark[u] = i
            tin[u] = i
            cav[ncav] = u
            ncav += 1
        head = 0
        while head < ncav:
            t = cav[head]
            head += 1
            for k in range(4):
                u = N[t, k]
                if u < 0 or tmark[u] == i:
                    continue
                tmark[u] = i
                r2 = R2[u]
                inside = False
                decided = False
                if r2 > 0.0:
                    e0, e1, e2 = C[u, 0] - x0, C[u, 1] - x1, C[u, 2] - x2
                    power = e0 * e0 + e1 * e1 + e2 * e2 - r2
                    if abs(power) > 1e-9 * r2:
                        inside = power < 0.0
                        decided = True
                if not decided:
                    a, b, c, dd = S[u, 0], S[u, 1], S[u, 2], S[u, 3]
                    a0, a1, a2 = P[a, 0] - x0, P[a, 1] - x1, P[a, 2] - x2
                    b0, b1, b2 = P[b, 0] - x0, P[b, 1] - x1, P[b, 2] - x2
                    c0, c1, c2 = P[c, 0] - x0, P[c, 1] - x1, P[c, 2] - x2
                    d0, d1, d2 = P[dd, 0] - x0, P[dd, 1] - x1, P[dd, 2] - x2
                    na = a0 * a0 + a1 * a1 + a2 * a2
                    nb = b0 * b0 + b1 * b1 + b2 * b2
                    nc = c0 * c0 + c1 * c1 + c2 * c2
                    nd = d0 * d0 + d1 * d1 + d2 * d2
                    ta = na * _det3(b0, b1, b2, c0, c1, c2, d0, d1, d2)
                    tb = nb * _det3(a0, a1, a2, c0, c1, c2, d0, d1, d2)
                    tc = nc * _det3(a0, a1, a2, b0, b1, b2, d0, d1, d2)
                    td = nd * _det3(a0, a1, a2, b0, b1, b2, c0, c1, c2)
                    # D = power(x) * orientation: negative strictly inside the sphere.
                    D = -ta + tb - tc + td
                    if r2 < 0.0:
                        # Flat: D vanishes for four cocircular points (either choice is exact;
                        # when x lies in their plane every term vanishes and the tetrahedron must
                        # join) and otherwise its sign is the limit of the sphere test.
                        inside = D <= INSPHERE_TOL * (abs(ta) + abs(tb) + abs(tc) + abs(td))
                    else:
                        # The error of a wrong choice grows with the distance of x from the
                        # sphere, so the tolerance is on the power, relative to |x - p|^2.
                        O = _det3(b0 - a0, b1 - a1, b2 - a2, c0 - a0, c1 - a1, c2 - a2,
                                  d0 - a0, d1 - a1, d2 - a2)
                        inside = D < INSPHERE_TOL * O * (na + nb + nc + nd)
                for p in range(cptr[cluster[u]], cptr[cluster[u] + 1]):
                    w = cmem[p]
                    tmark[w] = i
                    if inside:
                        tin[w] = i
                        cav[ncav] = w
                        ncav += 1
        # Sum in tetrahedron order, so that a point's bits do not depend on where the walk began.
        for ci in range(1, ncav):
            t = cav[ci]
            p = ci
            while p > 0 and cav[p - 1] > t:
                cav[p] = cav[p - 1]
                p -= 1
            cav[p] = t
        # Natural neighbours, coordinates relative to x.
        nv = 0
        delta = -1
        for ci in range(ncav):
            t = cav[ci]
            for k in range(4):
                v = S[t, k]
                if vmark[v] != i:
                    vmark[v] = i
                    vslot[v] = nv
                    verts[nv] = v
                    q[nv, 0] = P[v, 0] - x0
                    q[nv, 1] = P[v, 1] - x1
                    q[nv, 2] = P[v, 2] - x2
                    R[nv] = 0.0
                    qq[nv] = q[nv, 0] ** 2 + q[nv, 1] ** 2 + q[nv, 2] ** 2
                    if qq[nv] <= delta_tol2:
                        delta = v
                    nv += 1
        if delta >= 0:
            idx[i, 0] = delta
            wts[i, 0] = 1.0
            cnt[i] = 1
            status[i] = 0
            continue
        # Stolen volumes.
        for ci in range(ncav):
            t = cav[ci]
            cx0, cx1, cx2 = C[t, 0] - x0, C[t, 1] - x1, C[t, 2] - x2
            for k in range(4):
                sa = vslot[S[t, faces[k, 0]]]
                sb = vslot[S[t, faces[k, 1]]]
                sc = vslot[S[t, faces[k, 2]]]
                u = N[t, k]
                if u >= 0 and tin[u] == i:
                    if u > t:
                        w0, w1, w2 = C[u, 0] - x0, C[u, 1] - x1, C[u, 2] - x2
                        _face_term(q, R, sa, sb, sc, (cx1 * w2 - cx2 * w1) / 6.0,
                                   (cx2 * w0 - cx0 * w2) / 6.0, (cx0 * w1 - cx1 * w0) / 6.0)
                else:
                    _boundary_face(q, qq, R, sa, sb, sc, cx0, cx1, cx2)
        total = 0.0
        for j in range(nv):
            total += R[j]
        if not total > 0.0 or not np.isfinite(total):
            status[i] = 3
            continue
        bad = False
        kept = 0
        for j in range(nv):
            if R[j] < 0.0:
                if R[j] < -1e-6 * total:
                    bad = True
                R[j] = 0.0
            else:
                kept += 1
        if bad:
            status[i] = 3
            continue
        cnt[i] = kept
        if kept > width:
            status[i] = 2
            continue
        total = 0.0
        for j in range(nv):
            total += R[j]
        # Columns in increasing order: insertion sort of the kept neighbours.
        o = 0
        for j in range(nv):
            if R[j] > 0.0:
                v = verts[j]
                w = R[j] / total
                p = o
                while p > 0 and idx[i, p - 1] > v:
                    idx[i, p] = idx[i, p - 1]
                    wts[i, p] = wts[i, p - 1]
                    p -= 1
                idx[i, p] = v
                wts[i, p] = w
                o += 1
        status[i] = 0
