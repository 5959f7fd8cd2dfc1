"""A head fitted to a front photo and, if given, a side photo (DESIGN §1.3, issue 27).

What the photos measure, in the front photo's orthographic pixels ("pixel space",
q = (u, -v, depth towards the front camera); cameras.py takes perspective out):
- the feature points marked on the front photo: x and y; on the side photo (a 90-degree
  profile): its own u and v, through the side photo's view (sideview.SideView: scale, nod and
  place, solved with the head): depth and height (x from the front, z from the side, y from
  both: the seed's rule);
- the face mesh's other landmarks on the front photo (MediaPipe's 468, `front_mesh`), each a
  known point of the built-in head's skin (fit/data/mediapipe_on_ict.npz,
  tools/calibrate_mesh_points.py): x and y, weighted by how firmly the landmark keeps to its
  place from person to person;
- the side photo's silhouette: the head's outline there (outline.rim_outline) lies on it,
  measured along its normal. By default only the face's profile, from the hairline to the
  throat, which hair does not hide; with `head_outline` (short or no hair, a plain background,
  as on renders) all of it, and the front photo's silhouette too.
The identity (identity.py) is solved on all of these at once, and again with the perspective
depths, outline matches and rims of the last solution, for a few rounds. DFFD (fit.fit_person)
then moves the residual of the feature points only: x and y from the front; depth from the side
photo's points when a person gave them, else from the outline where it faces forward (a found
profile point may be a mislabelled bump). The fitted head is returned in the generic head's
units and pose, with the `PhotoPair` that projects it into both photos.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import numpy as np

from ..errors import MissingFeaturePointsError
from ..face.model import FaceModel
from .cameras import Camera, PhotoPair, PixelViews, photo_camera
from .landmarks import MESH_POINTS
from .outline import Outline, near_cut, profile_region, rim_outline
from .surface import SurfacePoints
from .targets import eye_separation

__all__ = ["Camera", "PhotoFit", "PhotoPair", "fit_photos", "photo_camera"]

ROUNDS = 8  # perspective and outline rounds (each re-solves the identity from the last)
#: Noise of a face-mesh landmark and of an outline point, as multiples of identity.NOISE: the
#: mesh's landmarks err together (a detector's bias moves its neighbours alike) and a
#: silhouette's points likewise, so each counts for less than a feature point.
MESH_NOISE = 2.0
OUTLINE_NOISE = 2.0
#: An outline point farther than this (eye distances) from the photo's outline is not matched.
OUTLINE_REACH = 0.25
RIM_CELL = 0.015  # eye distances: the grid on which a picture's outline is drawn to find the rim on it
TURN_SIGMA = 0.1  # radians: how far the head may nod between the two photos (prior)
#: A side point's noise (a multiple of identity.NOISE) by its confidence: given by a person or
#: found firmly (A), checked (B), rough (C).
CONFIDENCE_NOISE = {"given": 1.0, "A": 1.0, "B": 2.0, "C": 4.0}
X, Y, Z = np.eye(3)


@cache
def mesh_on_head() -> tuple[SurfacePoints, np.ndarray, int, int] | None:
    """(the face mesh's landmarks as points of the built-in head's skin, their spread (eye
    distances), the skin's vertex and triangle count) from fit/data/mediapipe_on_ict.npz."""
    path = resources.files(__package__).joinpath("data/mediapipe_on_ict.npz")
    if not path.is_file():
        return None
    with path.open("rb") as fh, np.load(fh) as d:
        return (SurfacePoints("skin", d["triangle"].astype(np.int64), d["bary"].astype(float)),
                d["spread"].astype(float), int(d["skin_vertices"]), int(d["skin_faces"]))


@dataclass
class PhotoFit:
    """A head fitted to photos: the face (in the generic face's units and pose), how it projects
    into the photos, the fit's report, and which points came from where."""

    face: FaceModel
    pair: PhotoPair
    fit: object  # fit.Fit
    measured: dict[str, str]  # point -> "front", "front+side", "front+outline", "side", ...
    from_prior: list[str]  # points of the face no photo measured: where the identity put them
    warnings: list[str]
    used: dict[str, int] = field(default_factory=dict)  # how many mesh landmarks and outline points were measured
    #: the fitted head's profile points on the side photo
    side_points: dict[str, np.ndarray] = field(default_factory=dict)


def _points_of(points) -> tuple[dict[str, np.ndarray], dict[str, str], np.ndarray | None, float | None]:
    """(points, confidence, mesh, facing) of a PhotoPoints or a plain {id: (u, v)} (all given)."""
    if points is None:
        return {}, {}, None, None
    if hasattr(points, "points"):
        return ({k: np.asarray(v, float) for k, v in points.points.items()}, dict(points.confidence),
                points.mesh, points.facing)
    return {k: np.asarray(v, float) for k, v in points.items()}, {}, None, None


def _facing_from_points(side: Mapping[str, np.ndarray], silhouette: np.ndarray | None = None) -> float:
    """+1 when the face looks towards +u on a side photo: its nose stands that way of the eyes,
    ears and the back of the skull, or of the middle of the head's silhouette."""
    behind = [side[k][0] for k in ("3.5", "3.6", "3.7", "3.8", "10.1", "10.2", "10.9", "10.10", "11.4", "11.6")
              if k in side]
    if not behind and silhouette is not None and np.any(silhouette):
        behind = [float(np.mean(np.nonzero(silhouette)[1])) + 0.5]
    if "9.3" in side and behind:
        return 1.0 if side["9.3"][0] > np.mean(behind) else -1.0
    return 1.0


class _Measured:
    """What the photos measure of a face: the points (rest positions, modes, noise) and, for a
    solution (w, s, R, t) in pixel space, the rows a round of the fit solves."""

    def __init__(self, face, front, side, side_confidence, modes, front_mesh, front_camera, side_camera,
                 sign, head_outline, side_silhouette, front_silhouette):
        from .identity import NOISE

        self.face, self.front, self.side, self.modes = face, front, side, modes
        self.front_camera, self.side_camera, self.sign = front_camera, side_camera, sign
        self.skin = face.parts.get("skin")
        self.skin_modes = modes.get("skin")
        self.k = next(iter(modes.values())).shape[0] if modes else 0
        self.es = eye_separation(face)
        table = mesh_on_head()
        skin = self.skin
        on_head = skin is not None and table is not None and (len(skin.vertices), len(skin.faces)) == table[2:]
        self.on_head = on_head and (not modes or "skin" in modes)
        self.ids = list(dict.fromkeys([*front, *side]))
        self.fit_ids = [k for k in self.ids if not modes or face.feature_points[k].part in modes]
        self.index = {k: i for i, k in enumerate(self.fit_ids)}
        self.side_noise = {k: CONFIDENCE_NOISE.get(side_confidence.get(k, "given"), 2.0) for k in side}
        self.side_confidence = side_confidence
        fps = [face.feature_points[k] for k in self.fit_ids]
        rest = [np.array([fp.position for fp in fps]).reshape(-1, 3)]
        basis = [np.array([modes[fp.part][:, fp.vertex].T if modes else np.zeros((3, 0)) for fp in fps]
                          ).reshape(len(fps), 3, self.k)]
        noise = [np.array([self.side_noise[k] if (k in side and k not in front) else 1.0 for k in self.fit_ids])]
        self.mesh = None
        if front_mesh is not None and self.on_head:
            from .landmarks import mesh_table

            points, spread = table[0], table[1]
            named = {i for row in mesh_table() for i in row.landmarks}
            rows = np.array([i for i in range(MESH_POINTS) if points.triangle[i] >= 0 and i not in named
                             and np.isfinite(spread[i])], np.int64)
            picked = SurfacePoints("skin", points.triangle[rows], points.bary[rows])
            rest.append(picked.positions(skin.vertices, skin.faces))
            basis.append(picked.modes(self.skin_modes, skin.faces) if modes else np.zeros((len(rows), 3, 0)))
            noise.append(MESH_NOISE * np.sqrt(1.0 + (spread[rows] / NOISE) ** 2))
            self.mesh = np.asarray(front_mesh, float)[rows]
        self.rest, self.basis, self.noise = np.concatenate(rest), np.concatenate(basis), np.concatenate(noise)
        self.n_fp, self.n_fixed = len(self.fit_ids), len(self.rest)
        self.n_mesh = 0 if self.mesh is None else len(self.mesh)
        self.side_outline = self.front_outline = None
        if side_silhouette is not None and side and self.on_head:
            self.side_outline, self.side_silhouette = Outline(side_silhouette), np.asarray(side_silhouette, bool)
            self.side_allowed = profile_region(face, head_outline)
        if front_silhouette is not None and head_outline and self.on_head:
            self.front_outline = Outline(front_silhouette)
            self.front_allowed = ~near_cut(skin, self.es)
        self.centre_rest = (skin or next(iter(face.parts.values()))).vertices.mean(axis=0)
        self.centre_modes = (self.skin_modes.mean(axis=1).T.astype(float) if skin is not None and modes
                             else np.zeros((3, self.k)))
        self.side_ids = [k for k in side if k in self.index]
        self.side_px = np.array([side[k] for k in self.side_ids]).reshape(-1, 2)

    # -- the head under a solution, in pixel space
    def vertex_modes(self, rows: np.ndarray) -> np.ndarray:
        if not self.modes:
            return np.zeros((len(rows), 3, 0))
        return self.skin_modes[:, rows].transpose(1, 2, 0).astype(float)

    def skin_at(self, state) -> np.ndarray:
        w, s, rot, t = state
        return s * (self.skin.vertices + (np.tensordot(w, self.skin_modes, axes=1) if self.modes else 0.0)) @ rot.T + t

    def centre_at(self, state) -> np.ndarray:
        w, s, rot, t = state
        return s * (self.centre_rest + self.centre_modes @ w) @ rot.T + t

    @staticmethod
    def posed(state, rest: np.ndarray, basis: np.ndarray) -> np.ndarray:
        """Points (rest + basis w) under a solution, in pixel space."""
        w, s, rot, t = state
        return s * (rest + basis @ w) @ rot.T + t

    def views(self, view, centre) -> PixelViews:
        """The photos' projections of pixel space with the head's centre at `centre` (pixel space)."""
        return PixelViews(self.front_camera, self.side_camera, view, float(centre[2]), float(centre[0]))

    def side_rim(self, sq, view, centre, s) -> np.ndarray:
        """The skin's vertices on the side photo's outline (orthographic until the view is known)."""
        away = np.tile(-self.sign * X, (len(sq), 1))
        if view is None:
            return rim_outline(self.skin, sq, away, sq[:, [2, 1]], self.side_allowed, max(RIM_CELL * self.es * s, 1.0))
        views = self.views(view, centre)
        to_camera = away if self.side_camera.focal is None else views.side_eye() - sq
        return rim_outline(self.skin, sq, to_camera, views.side(sq), self.side_allowed,
                           max(RIM_CELL * self.es * s * view.a, 1.0))

    def front_rim(self, sq, centre, s) -> np.ndarray:
        """The skin's vertices on the front photo's outline."""
        views = self.views(None, centre)
        to_camera = np.tile(Z, (len(sq), 1)) if self.front_camera.focal is None else views.front_eye() - sq
        return rim_outline(self.skin, sq, to_camera, views.front(sq), self.front_allowed, max(RIM_CELL * self.es * s, 1.0))

    # -- rows
    def front_rows(self, q, centre, contour_rows, s) -> tuple[list, list, list]:
        """The front photo's feature points and mesh (x and y) and its outline (along the normal)."""
        depth = q[:, 2] - centre[2]
        point, direction, value = [], [], []
        for k, uv in self.front.items():
            if k in self.index:
                u, v = self.front_camera.orthographic(uv, depth[self.index[k]])[0]
                point += [self.index[k]] * 2
                direction += [X, Y]
                value += [u, -v]
        if self.n_mesh:
            flat = self.front_camera.orthographic(self.mesh, depth[self.n_fp:self.n_fp + self.n_mesh])
            rows = np.arange(self.n_fp, self.n_fp + self.n_mesh)
            point += list(rows) * 2
            direction += [X] * self.n_mesh + [Y] * self.n_mesh
            value += list(flat[:, 0]) + list(-flat[:, 1])
        if len(contour_rows):
            seen = self.views(None, centre).front(q[contour_rows])
            distance, normal, inside = self.front_outline.at(seen)
            ok = inside & (np.abs(distance) < OUTLINE_REACH * self.es * s)
            goal = self.front_camera.orthographic(seen - distance[:, None] * normal, depth[contour_rows])
            for j in np.flatnonzero(ok):
                point.append(contour_rows[j])
                direction.append(np.array([normal[j, 0], -normal[j, 1], 0.0]))
                value.append(float(normal[j] @ goal[j]))
        return point, direction, value

    def side_start(self, state, sq, centre):
        """A first place of the side photo, for the head fitted to the front: its outline's best
        match from the nose tip, or the side points' similarity."""
        from .sideview import SideView, refine, register

        s = state[1]
        q = self.posed(state, self.rest, self.basis)
        fp_rows = np.array([self.index[k] for k in self.side_ids], np.int64)
        probe = SideView(1.0, 0.0, np.zeros(2), self.sign)
        if self.side_outline is not None and "9.3" in self.index and "9.3" in self.side:
            rim = self.side_rim(sq, None, centre, s)
            top_row = float(np.flatnonzero(self.side_silhouette.any(axis=1))[0])
            return register(probe.profile(sq[rim]), -self.sign * (sq[rim, 0] - centre[0]),
                            probe.profile(q[[self.index["9.3"]]])[0], self.side["9.3"], -float(np.max(sq[:, 1])),
                            top_row, self.sign, self.side_outline, self.side_camera, 0.5 * self.es * s)
        weight = np.array([1.0 / self.side_noise[k] ** 2 for k in self.side_ids])
        view, _ = refine(probe, np.zeros((0, 2)), np.zeros(0), None, self.side_camera, 1.0,
                         named_m=probe.profile(q[fp_rows]), named_across=-self.sign * (q[fp_rows, 0] - centre[0]),
                         named_px=self.side_px, named_weight=weight, rounds=3)
        return view

    def side_rows(self, q, centre, curve, curve_rows, view, s):
        """The side photo's rows (sideview pixels): its feature points (u and v), then the outline;
        and the outline's matches, vertex -> (normal, matched pixel)."""
        from .identity import SideRows

        across = -self.sign * (q[:, 0] - centre[0])
        fp_rows = np.array([self.index[k] for k in self.side_ids], np.int64)
        point, normal_rows, value = [], [], []
        flat = self.side_camera.orthographic(self.side_px, view.a * across[fp_rows])
        for j, i in enumerate(fp_rows):
            point += [i, i]
            normal_rows += [(1.0, 0.0), (0.0, 1.0)]
            value += [flat[j, 0], flat[j, 1]]
        matched = {}
        if len(curve):
            seen = self.views(view, centre).side(q[curve_rows])
            distance, normal, inside = self.side_outline.at(seen)
            ok = inside & (np.abs(distance) < OUTLINE_REACH * self.es * s * view.a)
            goal = self.side_camera.orthographic(seen - distance[:, None] * normal, view.a * across[curve_rows])
            for j in np.flatnonzero(ok):
                point.append(curve_rows[j])
                normal_rows.append(normal[j])
                value.append(float(normal[j] @ goal[j]))
                matched[int(curve[j])] = (normal[j], goal[j])
        rows = SideRows(np.array(point, np.int64), np.array(normal_rows, float).reshape(-1, 2), np.array(value), view,
                        TURN_SIGMA)
        return rows, matched

    # -- the fit
    def solve(self, sigma0: float):
        """((w, s, R, t), rho, side view, profile rim) after the rounds."""
        from .identity import solve_rows

        state = view = None
        curve = contour = np.zeros(0, np.int64)
        rho = None
        for round_ in range(ROUNDS + 1):
            centre = np.zeros(3)
            if state is not None:
                centre, sq, s = self.centre_at(state), self.skin_at(state), state[1]
                if self.front_outline is not None:
                    contour = self.front_rim(sq, centre, s)
                if self.side:
                    view = view or self.side_start(state, sq, centre)
                    if self.side_outline is not None:
                        curve = self.side_rim(sq, view, centre, s)
            extra = np.concatenate([curve, contour])
            rest = np.concatenate([self.rest, self.skin.vertices[extra]]) if len(extra) else self.rest
            basis = np.concatenate([self.basis, self.vertex_modes(extra)]) if len(extra) else self.basis
            noise = np.concatenate([self.noise, np.full(len(extra), OUTLINE_NOISE)])
            curve_rows = self.n_fixed + np.arange(len(curve))
            q = np.zeros_like(rest) if state is None else self.posed(state, rest, basis)
            s = 1.0 if state is None else state[1]
            point, direction, value = self.front_rows(q, centre, self.n_fixed + len(curve) + np.arange(len(contour)), s)
            side_rows = None
            if view is not None:
                side_rows, self.matched = self.side_rows(q, centre, curve, curve_rows, view, s)
            solution = solve_rows(rest, basis, np.array(point), np.array(direction), np.array(value), sigma0,
                                  noise_scale=noise, start=state, side=side_rows)
            w, s, rot, t, rho = solution[:5]
            view = solution[5] if side_rows is not None else view
            settled = state is not None and round_ >= 2 and np.abs(w - state[0]).max(initial=0.0) < 1e-3 \
                and abs(s / state[1] - 1) < 1e-4
            state = (w, s, rot, t)
            if settled or (not self.side and self.front_outline is None and self.front_camera.focal is None
                           and round_ >= 1):
                break
        self.used = {"mesh": self.n_mesh, "side outline": len(getattr(self, "matched", {})),
                     "front outline": len(contour)}
        return state, rho, view, curve

    def settle_view(self, view, state, targets, measured):
        """The side view that best shows the targets' heights (from the front) where the side
        photo marks them: with m = (sign z, -y) and z free (the side photo's u gives it), its v is
        tan(theta) u + (a / cos(theta)) (-y) + c, linear in the three."""
        from .sideview import SideView

        centre = self.centre_at(state)
        both = [k for k in self.side if k in targets and measured[k][1] and "front" in self.front_of(k)]
        if len(both) < 3:
            return view
        goal = np.array([targets[k] for k in both])
        flat = self.side_camera.orthographic(np.array([self.side[k] for k in both]),
                                             -self.sign * view.a * (goal[:, 0] - centre[0]))
        design = np.stack([flat[:, 0], -goal[:, 1], np.ones(len(both))], axis=1)
        (slope, stretch, c), *_ = np.linalg.lstsq(design, flat[:, 1], rcond=None)
        theta = float(np.arctan(slope))
        if not stretch > 0:
            return view
        return SideView(float(stretch * np.cos(theta)), theta,
                        np.array([view.offset[0], c + slope * view.offset[0]]), view.sign)

    def front_of(self, k: str) -> str:
        return "front" if k in self.front else ""

    def dffd_targets(self, state, view, curve) -> tuple[dict, dict, dict]:
        """(targets, measured, where each came from) for DFFD, in pixel space (module docstring)."""
        from scipy.spatial import cKDTree

        s = state[1]
        q = self.posed(state, self.rest, self.basis)
        centre = self.centre_at(state)
        rim = cKDTree(self.skin_at(state)[curve]) if len(curve) else None
        targets, measured, where = {}, {}, {}
        for k in self.ids:
            goal, mask = np.zeros(3), np.zeros(3, bool)
            i = self.index.get(k)
            at = q[i] if i is not None else centre  # where the perspective depths are taken
            for _ in range(3):  # the photos' own measurements, once known, give the depths
                if k in self.front:
                    u, v = self.front_camera.orthographic(self.front[k], at[2] - centre[2])[0]
                    goal[:2], mask[:2] = (u, -v), True
                given = self.side_confidence.get(k, "given") == "given"
                if k in self.side and view is not None and (given or self.side_outline is None):
                    across = -self.sign * view.a * (at[0] - centre[0])
                    m = view.back(self.side_camera.orthographic(self.side[k], across))[0]
                    goal[2], mask[2] = self.sign * m[0], True
                    if k not in self.front:
                        goal[1], mask[1] = -m[1], True
                at = np.where(mask, goal, at)
            source = ["front"] if k in self.front else []
            if mask[2]:
                source.append("side")
            if not mask[2] and i is not None and rim is not None and rim.query(q[i])[0] < 0.05 * self.es * s:
                seen = self.views(view, centre).side(q[[i]])
                distance, normal, inside = self.side_outline.at(seen)
                if inside[0] and abs(normal[0, 0]) > 0.7 and abs(distance[0]) < OUTLINE_REACH * self.es * s * view.a:
                    across = view.a * np.array([-self.sign * (q[i, 0] - centre[0])])
                    m = view.back(self.side_camera.orthographic(seen - distance[:, None] * normal, across))[0]
                    goal[2], mask[2] = self.sign * m[0], True
                    source.append("outline")
            if mask.any():
                targets[k], measured[k], where[k] = goal, mask, "+".join(source)
        return targets, measured, where


def fit_photos(face: FaceModel, front, side=None, *, modes: Mapping[str, np.ndarray] | None = None,
               facing: float | None = None, name: str | None = None, front_mesh: np.ndarray | None = None,
               side_silhouette: np.ndarray | None = None, front_silhouette: np.ndarray | None = None,
               front_camera: Camera | None = None, side_camera: Camera | None = None,
               head_outline: bool = False, dffd: bool = True) -> PhotoFit:
    """`face` fitted to landmarks (pixels) on a front photo and, if given, a side photo.

    `front` and `side` are `landmarks.PhotoPoints` (their confidence, mesh and facing used) or
    plain {"2.1": (u, v), ...} (taken as given by a person). With the built-in head, also
    `front_mesh` (468, 2), the face mesh's landmarks (default: the front PhotoPoints' own), and
    `side_silhouette`, the side photo's silhouette: the face's profile on it; with
    `head_outline` (the photos show the whole head's outline: short or no hair, a plain
    background) all of the side outline and `front_silhouette`'s too. Cameras default to
    orthographic ones; `photo_camera(image)` gives a photo's. `dffd=False` stops after the
    identity (a quick preview)."""
    from .fit import Fit, fit_person
    from .identity import NOISE, IdentityFit, shaped_by
    from .targets import parse_targets

    front, _, mesh_given, _ = _points_of(front)
    side, side_confidence, _, side_facing = _points_of(side)
    facing = side_facing if facing is None else facing
    modes = dict(modes or {})
    warnings: list[str] = []
    unknown = sorted((set(front) | set(side)) - set(face.feature_points))
    if unknown:
        warnings.append(f"landmarks for feature points the face does not define, ignored: {', '.join(unknown)}")
    front = {k: v for k, v in front.items() if k in face.feature_points}
    side = {k: v for k, v in side.items() if k in face.feature_points}
    if not head_outline:  # the top of a side photo's outline is hair, not the skull
        side = {k: v for k, v in side.items()
                if not (k.startswith("11.") and side_confidence.get(k, "given") != "given")}
    if side and side_silhouette is None and len(side) < 2:
        raise MissingFeaturePointsError("a side photo's landmarks need at least 2 points to be scaled to the front "
                                        f"photo's (found {len(side)}), or its silhouette")
    if len(set(front) | set(side)) < 3:
        raise MissingFeaturePointsError("fitting needs at least 3 landmarks on feature points the face defines, "
                                        f"found {len(set(front) | set(side))}")
    if facing is None and side:
        facing = _facing_from_points(side, side_silhouette)
    sign = 1.0 if (facing is None or facing > 0) else -1.0
    front_camera, side_camera = front_camera or Camera(None, (0.0, 0.0)), side_camera or Camera(None, (0.0, 0.0))
    problem = _Measured(face, front, side, side_confidence, modes, mesh_given if front_mesh is None else front_mesh,
                        front_camera, side_camera, sign, head_outline, side_silhouette, front_silhouette)
    state, rho, view, curve = problem.solve(NOISE * eye_separation(face))
    targets, measured, where = problem.dffd_targets(state, view, curve)
    for _ in range(3 if view is not None and problem.side_outline is None else 0):
        view = problem.settle_view(view, state, targets, measured)
        targets, measured, where = problem.dffd_targets(state, view, curve)

    w, s, rot, t = state
    shaped = shaped_by(face, modes, w)
    predicted = s * np.array([shaped.feature_point(k) for k in problem.fit_ids]).reshape(-1, 3) @ rot.T + t
    identity = IdentityFit(w, shaped, s, rot, t, list(problem.fit_ids), predicted, rho[:problem.n_fp])
    if dffd:
        fit = fit_person(face, targets, measured=measured, name=name, identity=identity)
    else:
        parse_targets(face, targets, measured)  # the checks fit_person makes
        aligned = shaped.deformed({k: identity.align(p.vertices) for k, p in shaped.parts.items()},
                                  {k: identity.align(fp.position) for k, fp in shaped.feature_points.items()
                                   if fp.part is None}, name=name or f"{face.name}-fitted")
        fit = Fit(aligned, identity, s, rot, t, targets=dict(zip(problem.fit_ids, predicted)))

    def home(p):  # pixel space -> the face's own units and pose: q = s R p + t
        return (np.asarray(p, float) - t) @ rot / s

    fitted = fit.face
    placed = fitted.deformed({k: home(p.vertices) for k, p in fitted.parts.items()},
                             {k: home(fp.position) for k, fp in fitted.feature_points.items() if fp.part is None},
                             name=name or f"{face.name}-fitted")
    placed.warnings = list(fitted.warnings)
    centre = problem.centre_at(state)
    pair = PhotoPair(1.0 / s, rot.T, -rot.T @ t / s, front_camera, side_camera if view is not None else None,
                     view, float(centre[2]), float(centre[0]))
    prior = sorted(k for k in face.feature_points if k not in where)
    on_side = {}
    if view is not None:
        profile_ids = [k for k, src in where.items() if "side" in src or "outline" in src]
        on_side = dict(zip(profile_ids, pair.side(np.array([placed.feature_point(k) for k in profile_ids]))))
    return PhotoFit(placed, pair, fit, where, prior, warnings + fit.warnings, problem.used, on_side)
