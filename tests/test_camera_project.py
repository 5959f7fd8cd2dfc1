"""render.camera.project: pixel positions of points, consistent with how frame_points frames them."""
import numpy as np

from fapplayer.render.camera import MARGIN, frame_points, project


def test_framed_points_land_inside_the_picture_with_the_margin():
    rng = np.random.default_rng(7)
    points = rng.normal(size=(200, 3)) * np.array([3.0, 5.0, 2.0]) + np.array([1.0, -2.0, 4.0])
    for view in ("front", "three-quarter", "profile"):
        size = (640, 480)
        pose, _ = frame_points(points, view, size[0] / size[1])
        px = project(points, pose, size)
        assert (px >= 0).all() and (px[:, 0] <= size[0]).all() and (px[:, 1] <= size[1]).all()
        # The tighter extent fills the picture less the margin, less the perspective shrinking of
        # points behind the front plane the framing is measured at.
        lo, hi = px.min(axis=0), px.max(axis=0)
        fill = max((hi[0] - lo[0]) / size[0], (hi[1] - lo[1]) / size[1])
        assert 0.6 <= fill <= 1 / (1 + MARGIN), view


def test_a_point_on_the_axis_is_the_centre_and_up_is_up():
    pose, distance = frame_points(np.array([[-1.0, -1, 0], [1, 1, 0]]), "front", 4 / 3)
    centre = pose[:3, 3] - pose[:3, 2] * distance
    px = project(np.array([centre, centre + [0, 0.5, 0], centre + [0.5, 0, 0]]), pose, (640, 480))
    np.testing.assert_allclose(px[0], [320, 240])
    assert px[1, 1] < 240 and px[2, 0] > 320  # up is a smaller row, +x (the face's left) is right


def test_mouth_box_holds_what_a_viseme_changes(face_and_animator):
    from fapplayer.mpeg4 import N_FAPS
    from fapplayer.play.sheet import SheetCell, mouth_box, render_cells

    face, _ = face_and_animator
    size = (160, 192)
    cells = [SheetCell(name, np.zeros(N_FAPS), {"viseme_select1": v, "viseme_select2": v, "viseme_blend": 63})
             for name, v in (("PP", 1), ("aa", 10))]
    closed, open_ = render_cells(cells, face=face, size=size)[0]
    change = np.abs(closed.astype(int) - open_).sum(axis=2)
    rows, cols = mouth_box(face, size)
    assert 0 <= rows.start < rows.stop <= size[1] and 0 <= cols.start < cols.stop <= size[0]
    area = (rows.stop - rows.start) * (cols.stop - cols.start)
    assert area < 0.25 * size[0] * size[1]
    inside = change[rows, cols].sum()
    # The lips and teeth change most densely; the jaw and chin below change less, the rest not at all.
    assert inside / area > 4 * (change.sum() - inside) / (change.size - area)
    assert inside > 0.4 * change.sum()
