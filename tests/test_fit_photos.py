"""Personalisation from two photos: landmarks -> the head, perspective cameras, the side photo's
view, outlines, and the photo texture (shading taken out, hidden texels left to other photos)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image
from test_fit import synthetic_head

from fapplayer.errors import MissingFeaturePointsError
from fapplayer.fit import similarity
from fapplayer.fit.cameras import Camera, photo_camera
from fapplayer.fit.outline import Outline, rim_outline
from fapplayer.fit.photos import fit_photos
from fapplayer.fit.sideview import similarity_2d
from fapplayer.fit.surface import SurfacePoints, closest_points, pixel_hits
from fapplayer.fit.texture import photo_texture, shading, sh_basis, unshaded


@pytest.fixture(scope="module")
def head():
    return synthetic_head()


def person(p):
    """Someone else's (still symmetric) face in the head's frame."""
    x, y, z = np.asarray(p, float).T
    return np.stack([x * (1 + 0.002 * y), y * 1.1, z * (1 + 2e-5 * x * x)], axis=-1)


def pinhole(points, focal, centre, distance, side=False):
    """Pixels of face-frame points (n, 3) on a camera `distance` in front of the face (or on its
    left, looking at its profile, the face looking towards -u) with this focal length."""
    points = np.atleast_2d(points)
    if side:  # camera on +x looking along -x: u towards -z (the face looks left), v down
        depth = distance - points[:, 0]
        flat = np.stack([-points[:, 2], -points[:, 1]], axis=1)
    else:
        depth = distance - points[:, 2]
        flat = np.stack([points[:, 0], -points[:, 1]], axis=1)
    if focal is None:
        return np.asarray(centre) + flat * 2.0
    return np.asarray(centre) + focal * flat / depth[:, None]


HIDDEN = ("3.5", "3.1", "3.3", "8.3", "10.1", "4.3")  # on the far side of the head from the side camera


def landmarks(head, hide=True, focal=None, nod=0.0):
    """The person's points on a front photo (640x480) and a side photo (600x400, another camera
    distance and, optionally, the head nodded by `nod` radians): orthographic without `focal`."""
    real = {k: person(fp.position) for k, fp in head.feature_points.items()}
    front = {k: pinhole(p, focal, (320, 240), 600.0)[0] for k, p in real.items() if k != "9.15"}
    c, s = math.cos(nod), math.sin(nod)
    nodded = {k: np.array([p[0], c * p[1] - s * p[2], s * p[1] + c * p[2]]) for k, p in real.items()}
    side = {k: pinhole(p, focal, (300, 200), 450.0, side=True)[0]
            for k, p in nodded.items() if not (hide and k in HIDDEN)}
    if focal is None:  # a smaller scale on the side photo, as from farther away
        side = {k: (v - [300, 200]) * 0.8 + [300, 200] for k, v in side.items()}
    return real, front, side


def test_landmarks_give_the_persons_shape(head):
    real, front, side = landmarks(head, hide=False)
    fit = fit_photos(head, front, side)
    ids = sorted(fit.measured)
    assert fit.measured["9.3"] == "front+side" and "9.15" in fit.measured  # on the side photo only
    src = np.array([real[k] for k in ids])
    dst = np.array([fit.face.feature_point(k) for k in ids])
    s, r, t = similarity(src, dst)  # the same shape up to a similarity
    assert np.abs(s * src @ r.T + t - dst).max() < 1e-3 * np.ptp(dst)
    # and the pair takes the fitted points back to where they were marked (but for those the
    # mouth and eye rules moved: the lips closed, an eye as a whole)
    for k in set(ids) - set(fit.fit.settled):
        if k in front:
            np.testing.assert_allclose(fit.pair.front(fit.face.feature_point(k)[None])[0], front[k], atol=0.05)
        if k in side:
            np.testing.assert_allclose(fit.pair.side(fit.face.feature_point(k)[None])[0], side[k], atol=0.05)


def test_points_hidden_on_the_side_photo_keep_the_fronts_x_and_y(head):
    real, front, side = landmarks(head)
    fit = fit_photos(head, front, side)
    for k in set(HIDDEN) - set(fit.fit.settled):
        assert fit.measured[k] == "front"
        np.testing.assert_allclose(fit.pair.front(fit.face.feature_point(k)[None])[0], front[k], atol=0.05)


def test_perspective_photos_are_fitted_through_their_cameras(head):
    focal = 900.0
    real, front, side = landmarks(head, hide=False, focal=focal)
    cameras = dict(front_camera=Camera(focal, (320.0, 240.0)), side_camera=Camera(focal, (300.0, 200.0)))
    fit = fit_photos(head, front, side, **cameras)
    flat = fit_photos(head, front, side)  # taken for orthographic pictures: the nose looks too big

    def misfit(f):
        ids = sorted(f.measured)
        src, dst = np.array([real[k] for k in ids]), np.array([f.face.feature_point(k) for k in ids])
        s, r, t = similarity(src, dst)
        return np.abs(s * src @ r.T + t - dst).max() / np.ptp(dst)

    assert misfit(fit) < 2e-3 < 5 * misfit(fit) < misfit(flat)
    for k in ("9.3", "10.2", "2.1", "11.1"):
        np.testing.assert_allclose(fit.pair.front(fit.face.feature_point(k)[None])[0], front[k], atol=0.1)
        np.testing.assert_allclose(fit.pair.side(fit.face.feature_point(k)[None])[0], side[k], atol=0.1)


def test_a_nod_between_the_photos_is_found(head):
    _, front, side = landmarks(head, hide=False, nod=math.radians(4.0))
    fit = fit_photos(head, front, side)
    assert math.degrees(abs(fit.pair.view.theta)) == pytest.approx(4.0, abs=0.3)
    assert fit.pair.view.sign == -1.0  # the face looks towards -u on the side photo


def test_too_few_side_points(head):
    _, front, side = landmarks(head)
    with pytest.raises(MissingFeaturePointsError, match="at least 2 points"):
        fit_photos(head, front, {"2.1": side["2.1"]})


def test_a_photos_camera_comes_from_its_exif_or_the_default_lens(tmp_path):
    from fapplayer.fit.cameras import DEFAULT_FOCAL
    from fapplayer.fit.personalise import read_photo

    image = Image.new("RGB", (300, 400))
    assert photo_camera(image).focal == pytest.approx(DEFAULT_FOCAL * 500)
    assert photo_camera(image, 321.0).focal == 321.0 and photo_camera(image).centre == (150.0, 200.0)
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = 50  # FocalLengthIn35mmFilm: a 50 mm lens
    image.save(tmp_path / "p.jpg", exif=exif)
    assert photo_camera(read_photo(tmp_path / "p.jpg")).focal == pytest.approx(50 / 43.27 * 500, rel=1e-3)


def test_similarity_2d_and_the_outlines_distance():
    rng = np.random.default_rng(3)
    src = rng.standard_normal((20, 2))
    angle, a, offset = 0.3, 1.7, np.array([5.0, -2.0])
    turn = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    got = similarity_2d(src, a * src @ turn.T + offset)
    np.testing.assert_allclose([got[0], got[1], *got[2]], [a, angle, *offset], atol=1e-9)
    yy, xx = np.mgrid[0:200, 0:200]
    disc = (xx + 0.5 - 100) ** 2 + (yy + 0.5 - 100) ** 2 < 60 ** 2
    distance, normal, inside = Outline(disc).at(np.array([[100.0, 100.0], [100.0, 170.0], [40.5, 100.0]]))
    assert inside.all() and distance[0] < -40 and abs(distance[1] - 10) < 1 and abs(distance[2]) < 1
    np.testing.assert_allclose(normal[1:], [[0, 1], [-1, 0]], atol=0.05)  # outward


def test_the_rim_of_a_sphere_seen_from_the_front():
    import trimesh

    from fapplayer.face.model import FacePart

    sphere = trimesh.creation.icosphere(subdivisions=4)
    part = FacePart("skin", "skin", np.asarray(sphere.vertices) * 10, np.asarray(sphere.faces))
    v = part.vertices
    rim = rim_outline(part, v, np.tile([0.0, 0.0, 1.0], (len(v), 1)), v[:, :2], np.ones(len(v), bool), 0.3)
    assert len(rim) > 50 and np.abs(v[rim, 2]).max() < 1.0  # the equator, seen from +z
    assert np.linalg.norm(v[rim, :2], axis=1).min() > 9.9


def test_points_on_a_surface():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    tri, bary, point = closest_points(vertices, faces, np.array([[0.2, 0.2, 5.0], [2.0, 2.0, 0.0]]))
    np.testing.assert_allclose(point, [[0.2, 0.2, 0.0], [1.0, 1.0, 0.0]], atol=1e-12)
    assert tri[0] == 0 and bary[1] @ [0, 0, 1] == pytest.approx(0) and point[1] @ [1, 1, 1] == pytest.approx(2)
    points = SurfacePoints("skin", tri, bary)
    np.testing.assert_allclose(points.positions(vertices, faces), point, atol=1e-12)
    modes = np.zeros((2, 4, 3))
    modes[1, :, 2] = 1.0  # the second mode lifts the square
    np.testing.assert_allclose(points.modes(modes, faces)[:, 2, 1], [1.0, 1.0])
    pixels = vertices[faces][..., :2] * 100
    hit_tri, hit_bary, depth = pixel_hits(np.array([[30.0, 30.0], [150.0, 50.0]]), pixels,
                                          np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]))
    assert list(hit_tri) == [0, -1] and depth[0] == pytest.approx(1.0)
    np.testing.assert_allclose(hit_bary[0], [0.4, 0.3, 0.3])


def test_shading_is_taken_out_and_albedo_kept():
    rng = np.random.default_rng(0)
    normals = rng.standard_normal((4000, 3))
    normals[:, 2] = np.abs(normals[:, 2])  # the half facing the camera
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    albedo = np.tile([200.0, 150.0, 120.0], (len(normals), 1))
    lips = np.arange(len(normals)) % 10 == 0
    albedo[lips] *= [0.7, 0.4, 0.4]
    light = np.array([-0.5, 0.6, 0.62]) / np.linalg.norm([-0.5, 0.6, 0.62])
    irradiance = 0.55 + 0.45 * np.clip(normals @ light, 0, None)  # within what unshaded corrects
    photo = albedo * irradiance[:, None]
    corrected = unshaded(photo, normals, shading(photo, normals, np.ones(len(normals))))
    skin = corrected[~lips] @ [0.299, 0.587, 0.114]
    before = photo[~lips] @ [0.299, 0.587, 0.114]
    assert skin.std() / skin.mean() < 0.25 * before.std() / before.mean()  # the light's gradient gone
    ratio = corrected[lips][:, 1].mean() / corrected[~lips][:, 1].mean()
    assert ratio == pytest.approx(0.4, abs=0.05)  # the lips stay darker: albedo, not shading
    assert sh_basis(normals).shape == (4000, 9)


def test_photo_texture_blends_front_and_side_by_visibility(head):
    real, front, side = landmarks(head, hide=False)
    fit = fit_photos(head, front, side)
    gradient = np.zeros((480, 640, 3), np.uint8)
    gradient[:, :, 0] = np.linspace(0, 255, 640)[None, :].astype(np.uint8)  # red grows to the right
    gradient[:, :, 2] = 60
    green = Image.new("RGB", (600, 400), (0, 200, 0))
    textured = photo_texture(fit.face, fit.pair, Image.fromarray(gradient), green, size=(256, 128),
                             remove_shading=False)
    skin = textured.parts["skin"]
    assert skin.texture.size == (256, 128) and skin.uv_faces.shape == skin.faces.shape
    assert textured.parts["eye_left"].texture is None  # eyes are not skin
    atlas = np.asarray(skin.texture, float)

    def texel(vertex):
        corner = np.argwhere(skin.faces == vertex)[0]
        u, v = skin.uv[skin.uv_faces[corner[0], corner[1]]]
        return atlas[min(int((1 - v) * 128), 127), int(u * 256) % 256]

    nose = texel(head.feature_points["9.3"].vertex)  # faces the front camera
    expected_red = fit.pair.front(fit.face.feature_point("9.3")[None])[0, 0] / 639 * 255
    assert nose[1] < 40 and abs(nose[0] - expected_red) < 20 and abs(nose[2] - 60) < 15
    for ear in ("10.1", "10.2"):  # face the side camera, or its mirror image does
        r, g, b = texel(head.feature_points[ear].vertex)
        assert g > 150 and r < 40, (ear, r, g, b)


def test_photo_texture_takes_the_photos_light_out(head):
    """A photo of an evenly coloured head lit from one side gives an even texture."""
    _, front, side = landmarks(head, hide=False)
    fit = fit_photos(head, front, side)
    skin = fit.face.parts["skin"]
    light = np.array([0.7, 0.3, 0.65]) / np.linalg.norm([0.7, 0.3, 0.65])
    # the "photo": each pixel the colour of the skin it shows, lit (nearest vertex splatted)
    pixels = fit.pair.front(skin.vertices)
    facing = skin.vertex_normals() @ fit.pair.front_view() > 0
    lit = 0.3 + 0.7 * np.clip(skin.vertex_normals() @ light, 0, None)
    photo = np.zeros((480, 640, 3))
    from scipy.interpolate import griddata

    yy, xx = np.mgrid[0:480, 0:640] + 0.5
    photo[..., :] = griddata(pixels[facing], lit[facing], (xx, yy), method="linear", fill_value=0.3)[..., None]
    photo = Image.fromarray(np.clip(photo * [210, 160, 130], 0, 255).astype(np.uint8))
    spread = {}
    for remove in (False, True):
        textured = photo_texture(fit.face, fit.pair, photo, None, size=(256, 128), remove_shading=remove)
        part = textured.parts["skin"]
        atlas = np.asarray(part.texture, float)
        seen = np.flatnonzero(facing & (skin.vertex_normals() @ fit.pair.front_view() > 0.5))
        corners = [np.argwhere(part.faces == v)[0] for v in seen]
        uv = np.array([part.uv[part.uv_faces[c[0], c[1]]] for c in corners])
        values = atlas[np.minimum(((1 - uv[:, 1]) * 128).astype(int), 127), (uv[:, 0] * 256).astype(int) % 256, 1]
        spread[remove] = values.std() / values.mean()
    assert spread[True] < 0.5 * spread[False]


def test_renders_of_a_person_give_their_head_through_outlines_and_cameras():
    """The built-in head rendered as someone else (front and profile, 256x256, the renderer's
    camera), the feature points where the render shows them, the outlines cut from the renders:
    the fitted head is nearer the person than the generic one and than the points alone make
    it, the side photo's view is found (no nod), and DFFD keeps within the shape bound."""
    from fapplayer.fit import SHAPE_BOUND, ict_identity_modes_100
    from fapplayer.fit.profile import silhouette
    from fapplayer.heads import default_face
    from fapplayer.render import Renderer
    from fapplayer.render.camera import FIELD_OF_VIEW, project

    head, modes = default_face(), ict_identity_modes_100()
    w = np.random.default_rng(7).standard_normal(100)
    truth = head.deformed({k: p.vertices + np.tensordot(w, modes[k], axes=1) for k, p in head.parts.items()})
    pictures = {}
    for view in ("front", "profile"):
        with Renderer(truth, (256, 256), view=view) as renderer:
            pictures[view] = (Image.fromarray(renderer.render()), renderer.camera_pose)
    seen = ("2.1", "3.5", "3.6", "3.7", "3.8", "3.11", "3.12", "8.3", "8.4", "9.3", "8.1", "8.2", "4.3", "4.4")
    front = {k: project(truth.feature_point(k)[None], pictures["front"][1], (256, 256))[0] for k in seen}
    side = {k: project(truth.feature_point(k)[None], pictures["profile"][1], (256, 256))[0]
            for k in ("9.3", "8.1", "8.2", "2.1")}
    camera = Camera(128 / math.tan(FIELD_OF_VIEW / 2), (128.0, 128.0))
    outlines = dict(front_silhouette=silhouette(pictures["front"][0]),
                    side_silhouette=silhouette(pictures["profile"][0]))
    fit = fit_photos(head, front, side, modes=modes, front_camera=camera, side_camera=camera, head_outline=True,
                     **outlines)

    def rms(face):
        a = np.concatenate([p.vertices for p in face.parts.values()])
        b = np.concatenate([p.vertices for p in truth.parts.values()])
        s, r, t = similarity(a, b)
        return float(np.sqrt(np.mean(np.sum((s * a @ r.T + t - b) ** 2, axis=1))))

    points_only = fit_photos(head, front, side, modes=modes, front_camera=camera, side_camera=camera)
    assert fit.used["side outline"] > 50 and fit.used["front outline"] > 50
    assert rms(fit.face) < 0.8 * min(rms(head), rms(points_only.face))  # 0.19 cm against 0.26 and 0.25
    assert abs(fit.pair.view.theta) < math.radians(2.0) and fit.pair.view.sign == -1.0
    assert fit.fit.shape_change <= SHAPE_BOUND
    for k in ("3.7", "9.3", "8.4"):  # the fitted head lies over the render where it was seen
        assert np.linalg.norm(fit.pair.front(fit.face.feature_point(k)[None])[0] - front[k]) < 1.0


def test_a_photo_is_read_upright_as_its_exif_orientation_says(tmp_path):
    """A phone stores an upright photo sideways with an orientation tag (6: turn 90 degrees clockwise)."""
    from PIL import Image

    from fapplayer.fit.cameras import FILM_DIAGONAL_MM, photo_camera
    from fapplayer.fit.personalise import read_photo

    stored = Image.new("RGB", (40, 20), (200, 150, 120))
    stored.paste((255, 0, 0), (0, 0, 8, 8))  # the top left corner as stored
    exif = Image.Exif()
    exif[0x0112] = 6
    exif.get_ifd(0x8769)[0xA405] = 28  # FocalLengthIn35mmFilm, in the Exif IFD, where photo_camera reads it
    stored.save(tmp_path / "phone.jpg", exif=exif, quality=95)
    photo = read_photo(tmp_path / "phone.jpg")
    assert photo.size == (20, 40)
    r, g, b = photo.getpixel((16, 3))  # stored top left, shown top right
    assert r > 200 and g < 100 and b < 100
    assert photo.getexif().get(0x0112, 1) == 1  # upright now: no tag left to turn it again
    assert photo_camera(photo).focal == pytest.approx(28 / FILM_DIAGONAL_MM * np.hypot(20, 40))  # the lens kept
