"""Renderer: pixels change when vertices do, textures the right way up, views, antialiasing, errors."""
from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest
import trimesh
from PIL import Image

from fapplayer.errors import BackendError
from fapplayer.face import FaceModel, FacePart, FeaturePoint
from fapplayer.mpeg4.fapu import Fapu
from fapplayer.render import Renderer, select_backend

SIZE = (160, 120)
BACKGROUND = (0.2, 0.3, 0.4)
BG_U8 = np.round(np.array(BACKGROUND) * 255)


def face_of(parts: list[FacePart], frame: np.ndarray | None = None) -> FaceModel:
    """A FaceModel around test parts; feature points at the corners of `frame` (or the parts)."""
    pts = frame if frame is not None else np.concatenate([p.vertices for p in parts])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    corners = np.array([[x, y, (lo[2] + hi[2]) / 2] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
    fps = {f"c{i}": FeaturePoint(f"c{i}", c) for i, c in enumerate(corners)}
    return FaceModel("test", {p.name: p for p in parts}, fps, Fapu(1, 1, 1, 1, 1))


def ball(name="skin", centre=(0, 0, 0), radius=1.0, color=(0.9, 0.7, 0.6, 1.0), role="skin") -> FacePart:
    """An icosphere part."""
    s = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    return FacePart(name, role, s.vertices + np.asarray(centre, float), s.faces, color=color)


def drawn(image: np.ndarray) -> np.ndarray:
    """Mask of pixels that are not background."""
    return np.abs(image.astype(float) - BG_U8).max(axis=2) > 12


@pytest.fixture(scope="module")
def ball_renderer():
    face = face_of([ball()])
    with Renderer(face, SIZE, background=BACKGROUND) as r:
        yield r, face


def test_image_shape_and_background(ball_renderer):
    r, _ = ball_renderer
    img = r.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert np.array_equal(img[0, 0], BG_U8.astype(np.uint8))
    mask = drawn(img)
    assert 0.2 < mask.mean() < 0.9  # the ball is framed: big, and not touching every edge
    assert mask[60, 80] and not mask[2, 2]


def test_frames_change_with_vertices_and_come_back(ball_renderer):
    r, face = ball_renderer
    rest = face.parts["skin"].vertices
    a = r.render({"skin": rest})
    stretched = rest * np.array([1.5, 1.0, 1.0])
    b = r.render({"skin": stretched})
    assert drawn(b).sum() > drawn(a).sum() * 1.3  # wider on screen: the buffer really was re-sent
    c = r.render({"skin": rest})
    assert np.array_equal(a, c)  # and back, exactly: nothing stale, nothing accumulated


def test_normals_follow_the_deformation(ball_renderer):
    r, face = ball_renderer
    rest = face.parts["skin"].vertices
    a = r.render({"skin": rest})
    # A rotation of the ball about its view axis leaves the silhouette alone, but not the shading
    # when normals are recomputed: here the ball is turned upside down (y -> -y, z -> -z).
    turned = rest * np.array([1.0, -1.0, -1.0])
    b = r.render({"skin": turned})
    assert (drawn(a) != drawn(b)).sum() <= 4
    # A sphere's normals are radial: the same picture, whatever the vertex order.
    assert np.abs(a.astype(int) - b).mean() < 0.2
    flat = rest.copy()
    flat[:, 2] *= 0.05  # squashed to a disc facing the camera: the shading must become flat
    c = r.render({"skin": flat}).astype(float)
    centre_a, centre_c = a[40:80, 60:100].astype(float), c[40:80, 60:100]
    assert centre_c.std(axis=(0, 1)).mean() < centre_a.std(axis=(0, 1)).mean() * 0.6


def test_unchanged_parts_are_not_resent():
    face = face_of([ball("a", (-1.2, 0, 0)), ball("b", (1.2, 0, 0), color=(0.2, 0.8, 0.2, 1))])
    with Renderer(face, SIZE, background=BACKGROUND) as r:
        first = r.render()
        assert r.update({"a": face.parts["a"].vertices, "b": face.parts["b"].vertices}) == []
        moved = face.parts["b"].vertices + (0, 0.5, 0)
        assert r.update({"b": moved}) == ["b"]
        second = r.render()
        third = r.render({"a": face.parts["a"].vertices})  # b keeps its last positions
        left = slice(0, 80)
        assert np.array_equal(first[:, left], second[:, left])  # a untouched
        assert not np.array_equal(first[:, 80:], second[:, 80:])  # b moved up
        assert np.array_equal(second, third)


def test_a_frame_where_nothing_moved_is_not_drawn_again():
    face = face_of([ball("a", (-1.2, 0, 0)), ball("b", (1.2, 0, 0), color=(0.2, 0.8, 0.2, 1))])
    with Renderer(face, SIZE, background=BACKGROUND) as r:
        drawn = r.render()
        first = drawn.copy()
        same = r.render({"a": face.parts["a"].vertices})  # given, but where it already was
        assert (r.frames_rendered, r.frames_drawn) == (2, 1)
        assert np.array_equal(first, same)
        # Pictures are read-only views of their frame's read-back: no caller can spoil a repeat.
        for picture in (drawn, same):
            with pytest.raises(ValueError, match="read-only"):
                picture[:] = 0
        assert np.array_equal(r.render(), first)
        moved = r.render({"b": face.parts["b"].vertices + (0, 0.5, 0)})
        assert r.frames_drawn == 2 and not np.array_equal(moved, first)
        # A prepared frame with a change is drawn, one without is not.
        back = r.prepare({"b": face.parts["b"].vertices})
        assert list(back.buffers) == ["b"]
        assert np.array_equal(r.render(back), first) and r.frames_drawn == 3
        r.render(r.prepare({"b": face.parts["b"].vertices}))
        assert r.frames_drawn == 3


def test_pictures_drawn_one_ahead_match_frame_by_frame_rendering():
    face = face_of([ball("a", (-1.2, 0, 0)), ball("b", (1.2, 0, 0), color=(0.2, 0.8, 0.2, 1), role="other")])
    a, b = face.parts["a"].vertices, face.parts["b"].vertices
    frames = [None, {"a": a + (0, 0.4, 0)}, {"a": a + (0, 0.4, 0)}, {"b": b - (0, 0.4, 0)}, None,
              {"a": a}, {"a": a}, {"b": b}]
    with Renderer(face, SIZE, background=BACKGROUND) as r:
        one_by_one = [r.render(parts).copy() for parts in frames]
    with Renderer(face, SIZE, background=BACKGROUND) as r:
        ahead = list(r.pictures((parts, k) for k, parts in enumerate(frames)))
        # Frames where nothing moved (2, 4, 6) are not drawn again; every frame gets its picture, in order.
        assert (r.frames_rendered, r.frames_drawn) == (8, 5)
    assert [k for _, k in ahead] == list(range(8))
    for k, (picture, _) in enumerate(ahead):
        assert np.array_equal(picture, one_by_one[k]), k
    assert not np.array_equal(ahead[1][0], ahead[0][0]) and np.array_equal(ahead[7][0], ahead[0][0])
    # Drawings made into pictures later, in another thread (as play's writer does), once the
    # renderer has drawn on into both of its framebuffers and closed: the same pictures.
    with Renderer(face, SIZE, background=BACKGROUND) as r:
        drawings = list(r.drawings((parts, k) for k, parts in enumerate(frames)))
    assert drawings[2][0] is drawings[1][0]  # a frame that holds still shares the drawing before it
    made = {}
    worker = threading.Thread(target=lambda: made.update({k: d.picture() for d, k in drawings}))
    worker.start()
    worker.join()
    for k in range(8):
        assert np.array_equal(made[k], one_by_one[k]), k
        assert not made[k].flags.writeable


def test_wrong_part_name_or_shape_is_an_error(ball_renderer):
    r, face = ball_renderer
    with pytest.raises(ValueError, match="unknown part"):
        r.render({"nose": face.parts["skin"].vertices})
    with pytest.raises(ValueError, match="expected"):
        r.render({"skin": face.parts["skin"].vertices[:10]})


def test_texture_is_the_right_way_up():
    # Top half red, bottom half blue, a green strip on the image's left: uv origin bottom-left.
    img = np.zeros((64, 64, 3), np.uint8)
    img[:32], img[32:], img[:, :16] = (255, 0, 0), (0, 0, 255), (0, 255, 0)
    v = np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float)
    uv = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    quad = FacePart("q", "skin", v, [(0, 1, 2), (0, 2, 3)], uv=uv, texture=Image.fromarray(img))
    with Renderer(face_of([quad]), SIZE, background=(1, 1, 1)) as r:
        out = r.render().astype(int)
    top, bottom, left = out[25, 100], out[95, 100], out[60, 40]
    assert top[0] > 200 and top[2] < 80, top
    assert bottom[2] > 200 and bottom[0] < 80, bottom
    assert left[1] > 200 and left[0] < 80, left


def test_rgb_texture_of_odd_width_is_not_skewed():
    # 33 RGB pixels make 99-byte rows: read with a 4-byte alignment they would shear into stripes
    # that mix channels (green appears where the image has only red and blue).
    img = np.zeros((17, 33, 3), np.uint8)
    img[:, :16], img[:, 16:] = (255, 0, 0), (0, 0, 255)
    v = np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float)
    uv = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    quad = FacePart("q", "skin", v, [(0, 1, 2), (0, 2, 3)], uv=uv, texture=Image.fromarray(img))
    with Renderer(face_of([quad]), SIZE, background=(1, 1, 1)) as r:
        out = r.render().astype(int)
    inside = drawn(out) & (np.abs(out - 255).max(axis=2) > 12)
    pixels = out[inside]
    assert len(pixels) > 1000
    # Edges blend with the white background (pink, light blue) but are never green-dominant.
    green = pixels[:, 1] > np.maximum(pixels[:, 0], pixels[:, 2]) + 20
    assert not green.any(), "channels mixed: the texture rows were read skewed"
    assert (pixels[:, 0] > 150).sum() > 300 and (pixels[:, 2] > 150).sum() > 300


def test_seam_split_vertices_follow_their_vertex():
    # One vertex with two uvs (a seam): both render copies must move with it.
    v = np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float)
    faces = [(0, 1, 2), (0, 2, 3)]
    uv = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5)], float)
    uv_faces = [(0, 1, 2), (4, 2, 3)]  # vertex 0 has uv 0 in one triangle, uv 4 in the other
    tex = Image.fromarray(np.full((8, 8, 3), 200, np.uint8))
    quad = FacePart("q", "skin", v, faces, uv=uv, uv_faces=uv_faces, texture=tex)
    assert len(quad.render_arrays().vertex_index) == 5
    frame = np.array([(-2, -2, 0), (2, 2, 0)], float)
    with Renderer(face_of([quad], frame), SIZE, background=BACKGROUND) as r:
        a = r.render()
        moved = v.copy()
        moved[0] = (-2, -2, 0)  # pull the seam corner outwards
        b = r.render({"q": moved})
    grown = drawn(b) & ~drawn(a)
    ys, xs = np.nonzero(grown)
    assert len(ys) > 50
    # Both triangles grew towards the bottom-left corner, leaving no crack along the diagonal.
    assert xs.mean() < 80 and ys.mean() > 60


def test_views_frame_the_face_from_the_side():
    # A big ball with a red "nose" on +z: in profile (camera at the face's left, +x) the nose
    # points to the viewer's left; in front it is in the middle.
    head = ball()
    nose = ball("nose", (0, 0, 1.0), 0.3, (1, 0, 0, 1), role="other")
    face = face_of([head, nose], np.concatenate([head.vertices, nose.vertices]))
    centres = {}
    for view in ("front", "three-quarter", "profile"):
        with Renderer(face, SIZE, view=view, background=(1, 1, 1)) as r:
            img = r.render().astype(int)
        red = (img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] < 90)
        assert red.sum() > 20, view
        centres[view] = np.nonzero(red)[1].mean()
    assert abs(centres["front"] - 80) < 6
    assert centres["profile"] < centres["three-quarter"] < centres["front"] - 5


@pytest.mark.parametrize("size, factor", [(SIZE, 1.5), ((161, 121), 2)])
def test_edges_are_antialiased_on_egl(size, factor):
    c, s = np.cos(0.3), np.sin(0.3)
    v = np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float) @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    quad = FacePart("q", "skin", v, [(0, 1, 2), (0, 2, 3)], color=(0, 0, 0, 1))
    with Renderer(face_of([quad], v * 1.3), size, background=(1, 1, 1), backend="egl") as r:
        grey = r.render().astype(float).mean(axis=2)
    assert grey.shape == (size[1], size[0])
    assert r.supersampling == factor  # 3:2 where the size is even, else 2:1
    # Drawn once at its own size, every pixel would be either the dark quad or white; drawn
    # larger and shrunk, the rotated edges are blended.
    assert ((grey > 80) & (grey < 200)).sum() > 60
    assert grey.min() < 60 and grey.max() > 250  # the inside (dark, lit) and the outside keep their colours


def test_shrinking_kernels_are_area_means():
    from fapplayer.render.kernels import shrink_half, shrink_two_thirds

    rng = np.random.default_rng(3)
    drawing = rng.integers(0, 256, (36, 48, 4), dtype=np.uint8)
    drawing[:3, :3] = 255  # the largest sums: no overflow, and 255 stays 255
    wide = drawing.astype(np.int64)
    half = np.empty((18, 24, 4), np.uint8)
    shrink_half(drawing.view(np.uint32)[..., 0], half.view(np.uint32)[..., 0])
    blocks = wide.reshape(18, 2, 24, 2, 4).sum(axis=(1, 3))
    assert np.array_equal(half, (blocks + 2) // 4)
    thirds = np.empty((24, 32, 3), np.uint8)
    shrink_two_thirds(drawing, thirds)
    thirds = thirds[::-1]  # the drawing is bottom row first, the picture top row first
    # Each output pixel covers 1.5 x 1.5 drawing pixels: weights 2/3 and 1/3 along each axis.
    weights = np.array([[2, 1, 0], [0, 1, 2]])
    sums = np.einsum("ai,YiXjc,bj->YaXbc", weights, wide.reshape(12, 3, 16, 3, 4), weights).reshape(24, 32, 4)[..., :3]
    assert np.array_equal(thirds, (sums + 4) // 9)
    assert (thirds[0, 0] == 255).all() and (half[0, 0] == 255).all()
    # The multiply-and-shift division by 9 holds for every possible sum, not only these.
    v = np.arange(9 * 255 + 1)
    assert np.array_equal((v * 7282 + 32768) >> 16, (v + 4) // 9)


def test_output_is_deterministic():
    face = face_of([ball()])
    images = []
    for _ in range(2):
        with Renderer(face, SIZE, background=BACKGROUND) as r:
            images.append(r.render())
    assert np.array_equal(images[0], images[1])


def test_empty_frame_is_an_error(ball_renderer):
    r, face = ball_renderer
    away = face.parts["skin"].vertices + (1000.0, 0, 0)
    with pytest.raises(BackendError, match="empty"):
        r.render({"skin": away})
    r.render({"skin": face.parts["skin"].vertices})  # and the renderer still works


def test_unknown_backend_and_mixing_backends():
    with pytest.raises(BackendError, match="unknown backend"):
        select_backend("vulkan")
    face = face_of([ball()])
    Renderer(face, SIZE).close()  # EGL is now bound in this process
    with pytest.raises(BackendError, match="cannot be mixed"):
        select_backend("osmesa")


def run_python(code: str, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    """Run code in a fresh interpreter (each GL backend needs its own process)."""
    import os

    env = dict(os.environ, **(env_extra or {}))
    env.pop("PYOPENGL_PLATFORM", None)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, timeout=120)


def test_missing_library_names_the_apt_package():
    proc = run_python(
        """
        from fapplayer.errors import BackendError
        from fapplayer.render import egl, select_backend
        egl.LIBRARIES = ("libEGL-not-here.so.9",)
        try:
            select_backend("egl")
        except BackendError as e:
            print(e.user_message())
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert "apt-get install libegl1" in proc.stdout
    assert "Traceback" not in proc.stdout + proc.stderr


def test_osmesa_backend_renders_the_same_face(tmp_path, ball_renderer):
    r, _ = ball_renderer
    egl_image = r.render()
    out = tmp_path / "osmesa.npy"
    proc = run_python(
        f"""
        import numpy as np, sys
        sys.path.insert(0, {str(__import__('pathlib').Path(__file__).parent)!r})
        from test_render import face_of, ball, SIZE, BACKGROUND
        from fapplayer.render import Renderer
        with Renderer(face_of([ball()]), SIZE, background=BACKGROUND) as r:
            assert r.backend == "osmesa", r.backend
            np.save({str(out)!r}, r.render())
        """,
        {"FAPPLAYER_BACKEND": "osmesa"},
    )
    assert proc.returncode == 0, proc.stderr
    img = np.load(out)
    assert img.shape == egl_image.shape
    # Same scene, another rasteriser without antialiasing: the same picture up to edge pixels.
    assert (drawn(img) != drawn(egl_image)).mean() < 0.02
    assert np.abs(img.astype(int) - egl_image).mean() < 3


def test_blended_layers_of_one_part_show_through():
    # One RGBA-textured part, two layers: a clear front layer listed first, an opaque red one
    # behind. Drawn in list order the clear layer's depth would hide the red (hair on hair).
    tex = np.zeros((8, 16, 4), np.uint8)
    tex[:, 8:] = (255, 0, 0, 255)  # right half: opaque red; left half: fully clear
    square = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], float)
    front = np.c_[square, np.full(4, 0.5)]
    back = np.c_[square * 1.2, np.zeros(4)]
    uv = np.array([(0.1, 0.1), (0.4, 0.1), (0.4, 0.9), (0.1, 0.9), (0.6, 0.1), (0.9, 0.1), (0.9, 0.9), (0.6, 0.9)])
    faces = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7)]
    layers = FacePart("hair", "other", np.vstack([front, back]), faces, uv=uv, texture=Image.fromarray(tex, "RGBA"))
    with Renderer(face_of([layers]), SIZE, background=(1, 1, 1)) as r:
        img = r.render().astype(int)
    centre = img[60, 80]
    assert centre[0] > 180 and centre[1] < 80, centre


def test_back_faces_culled_only_where_never_seen():
    from fapplayer.render.surfaces import outward_share

    outward = ball()
    inward = FacePart("skin", "skin", outward.vertices, outward.faces[:, ::-1], color=outward.color)
    assert outward_share(outward) > 0.9 and outward_share(inward) < -0.9
    images = {}
    for part in (outward, inward):
        with Renderer(face_of([part]), SIZE, background=BACKGROUND) as r:
            images[outward_share(part) > 0] = r.render()
            sided = r.parts["skin"].primitive.material.doubleSided
        assert sided == (outward_share(part) < 0)  # the outward ball is culled, the inward one not
    # Seen from outside, an inside-out ball is still drawn (from both sides), with the same outline.
    assert (drawn(images[True]) != drawn(images[False])).mean() < 0.01


def test_vertex_lighting_model():
    from fapplayer.render.lighting import ROLE_FINISH, ThreePointLighting

    camera = np.array([0.0, 0.0, 10.0])
    light = ThreePointLighting(camera, [(np.array([0.0, 1.0, 1.0]), 0.8)])
    pts = np.zeros((4, 3))
    normals = np.array([[0, 0.7071, 0.7071], [0, -0.7071, 0.7071], [0, -0.7071, -0.7071], [0, 0, 1.0]])
    out = np.zeros((4, 7), np.float32)
    skin = ROLE_FINISH["skin"]
    light.shade_into(pts, normals, np.arange(4), np.zeros(3), np.array([0.6, 0.4, 0.3]), skin, out, 3)
    lit, away, back, front = out[:, 3:6]
    assert (lit > away).all()  # facing the light is brighter
    assert np.allclose(back, lit, atol=1e-6)  # a back face is lit as seen from the camera's side
    assert lit[0] > lit[1] > lit[2]  # the albedo's hue survives
    assert (out[:, :3] == 0).all() and (out[:, 6] == 0).all()  # positions written, alpha untouched
    white = np.zeros((1, 7), np.float32)
    light.shade_into(pts[:1], normals[3:], np.arange(1), np.zeros(3), np.ones(3), skin, white, 3)
    assert 0.7 < white[0, 3] <= 1.0 and np.ptp(white[0, 3:6]) == 0  # a texture multiplier is grey


def _shade(normals, camera=(0.0, 0.0, 10.0), light=((0.0, 0.0, 1.0), 0.8), finish=None, albedo=(1.0, 1.0, 1.0)):
    """Linear light (decoded from the display colour) of unit `normals` at the origin."""
    from fapplayer.render.lighting import GAMMA, Finish, ThreePointLighting

    n = np.asarray(normals, float).reshape(-1, 3)
    lighting = ThreePointLighting(np.asarray(camera, float), [(np.asarray(light[0], float), light[1])])
    out = np.zeros((len(n), 7), np.float32)
    lighting.shade_into(np.zeros((len(n), 3)), n, np.arange(len(n)), np.zeros(3), np.asarray(albedo, float),
                        finish or Finish(0.0, 10.0), out, 3)
    return out[:, 3:6].astype(float) ** GAMMA


def test_diffuse_light_is_wrapped_lambert_at_known_angles():
    """A light of intensity 0.8: full at 0 degrees, (w / (1 + w))^2 of it at 90, none past the wrap."""
    from fapplayer.render.lighting import AMBIENT_GROUND, AMBIENT_SKY, WRAP

    ambient = (AMBIENT_SKY + AMBIENT_GROUND) / 2  # normals in the horizontal plane: half sky, half ground
    angles = np.radians([0.0, 60.0, 90.0, 120.0])
    # Seen from the side (camera on +x) so that no normal is flipped towards the camera.
    lit = _shade(np.stack([np.sin(angles), np.zeros(4), np.cos(angles)], 1), camera=(10.0, 0.0, 0.1))[:, 0]
    expected = ambient + 0.8 * np.clip((np.cos(angles) + WRAP) / (1 + WRAP), 0, None) ** 2
    np.testing.assert_allclose(lit, np.minimum(expected, 1.0), rtol=0.01, atol=0.002)
    assert lit[3] == pytest.approx(ambient, abs=0.002)  # cos 120 = -0.5 lies past the wrap (-0.35)


def test_brightness_falls_monotonically_with_the_angle_to_the_light():
    # Camera on +x: every normal of the sweep faces it, so none is flipped as a back face.
    angles = np.radians(np.linspace(0.0, 175.0, 71))
    lit = _shade(np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], 1), camera=(10.0, 0.0, 0.0))
    assert np.all(np.diff(lit[:, 0]) <= 1e-6) and lit[0, 0] > lit[-1, 0]
    # The same angle on either side of the light is the same brightness (camera on the light's axis).
    front = angles[angles < np.radians(89)]
    right = _shade(np.stack([np.sin(front), np.zeros_like(front), np.cos(front)], 1))
    left = _shade(np.stack([-np.sin(front), np.zeros_like(front), np.cos(front)], 1))
    np.testing.assert_allclose(left, right, atol=1e-6)


def test_highlights_are_glossier_on_eyes_than_on_skin_and_colour_keeps_its_hue():
    from fapplayer.render.lighting import ROLE_FINISH

    # The mirror direction between light (+z) and camera (+z): the normal +z.
    normal = [[0.0, 0.0, 1.0]]
    skin, eye = (_shade(normal, finish=ROLE_FINISH[r], albedo=(0.3, 0.3, 0.3))[0, 0] for r in ("skin", "left_eye"))
    matte = _shade(normal, albedo=(0.3, 0.3, 0.3))[0, 0]
    assert matte < skin < eye
    r, g, b = _shade(normal, albedo=(0.6, 0.4, 0.3))[0]
    assert r > g > b


def test_seam_split_vertices_take_their_vertex_colour_and_the_origin_is_subtracted():
    from fapplayer.render.lighting import ROLE_FINISH, ThreePointLighting

    rng = np.random.default_rng(7)
    p = rng.normal(size=(50, 3))
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    lighting = ThreePointLighting(np.array([0.3, 0.2, 6.0]), [(np.array([0.5, 0.6, 1.0]), 0.8)])
    vertex_index = np.r_[np.arange(50), rng.integers(0, 50, 20)]
    origin = np.array([0.1, -0.2, 0.3])
    out = np.zeros((len(vertex_index), 7), np.float32)
    lighting.shade_into(p, n, vertex_index, origin, np.array([0.7, 0.45, 0.35]), ROLE_FINISH["skin"], out, 3)
    np.testing.assert_array_equal(out[50:, 3:6], out[vertex_index[50:], 3:6])
    np.testing.assert_allclose(out[:, :3], (p - origin)[vertex_index], atol=1e-6)


def test_the_renderer_and_the_face_model_compute_the_same_vertex_normals():
    """Two implementations of one answer (a compiled per-frame kernel, numpy at set-up): held equal."""
    from fapplayer.render.kernels import vertex_faces, vertex_normals

    sphere = trimesh.creation.icosphere(subdivisions=2)
    vertices = np.vstack([sphere.vertices * [1.0, 1.3, 0.8], [[5.0, 5.0, 5.0]]])  # the last vertex is in no face
    part = FacePart("ball", "skin", vertices, sphere.faces)
    pointer, incident = vertex_faces(part.faces, len(part.vertices))
    compiled = vertex_normals(part.vertices, part.faces, pointer, incident, np.zeros((len(part.faces), 3)),
                              np.zeros_like(part.vertices))
    np.testing.assert_allclose(compiled, part.vertex_normals(), atol=1e-12)
    np.testing.assert_array_equal(part.vertex_normals()[-1], [0.0, 0.0, 1.0])


def test_closing_one_renderer_leaves_the_others_working():
    # All EGL contexts share one display; closing a renderer must not terminate it under the rest.
    face = face_of([ball()])
    first, second = Renderer(face, SIZE, background=BACKGROUND), Renderer(face, SIZE, background=BACKGROUND)
    before = second.render()
    first.close()
    assert np.array_equal(second.render(), before)
    second.close()
    with Renderer(face, SIZE, background=BACKGROUND) as third:  # and a new one starts afterwards
        assert np.array_equal(third.render(), before)
    with pytest.raises(BackendError, match="closed"):
        second.render()
