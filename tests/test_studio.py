"""The personalisation page (`fapplayer fit --interactive`) in a real browser (headless Chromium on
software WebGL): a point dragged with the mouse moves, the head follows it at once and again
after the fit, and Save writes the moved point and the head that follows it. Skipped, saying
why, where Chromium is absent (`make setup` installs Debian's chromium).

The photos are renders of the built-in head (front and profile) with its feature points
projected by the renderer's camera, given as points (as --front-landmarks and --side-landmarks
give them), so the test needs neither the photos extra nor real photos; the fit is DFFD alone
(no identity modes), which keeps each fit to a few seconds here.
"""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
from chromium import start_chromium

SIZE = (1280, 760)
PHOTO = (360, 360)
POINT, DRAG = "2.1", (0.0, 6.0)  # the bottom of the chin, 6 photo pixels down (0.07 of the eye distance)
PROFILE = ("9.3", "9.15", "8.1", "2.2", "2.3", "8.2", "2.10", "2.1", "11.4")  # what a profile's curve shows


@pytest.fixture(scope="module")
def browser():
    chromium = start_chromium(SIZE)
    yield chromium
    chromium.close()


def photo_of(face, view: str):
    """A render of `face` and the pixels of its feature points on it (the renderer's own camera)."""
    from PIL import Image

    from fapplayer.render import Renderer
    from fapplayer.render.camera import project

    with Renderer(face, PHOTO, view=view) as renderer:
        image = Image.fromarray(np.asarray(renderer.render())).convert("RGB")
        pose = renderer.camera_pose
    ids = list(face.feature_points)
    pixels = project(np.array([face.feature_point(k) for k in ids]), pose, PHOTO)
    return image, dict(zip(ids, pixels))


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from fapplayer.fit.landmarks import mesh_table
    from fapplayer.heads import default_face
    from fapplayer.fit.personalise import FitOutputs
    from fapplayer.web.studio import Studio, StudioServer

    face = default_face()
    folder = tmp_path_factory.mktemp("studio")
    front_image, front_px = photo_of(face, "front")
    side_image, side_px = photo_of(face, "profile")
    # the points a front photo's detector gives, and those of a profile's curve
    front = {row.fp: front_px[row.fp] for row in mesh_table() if row.fp in front_px}
    side = {k: side_px[k] for k in PROFILE}
    from fapplayer.fit.personalise import find_points, given_points

    for view, image in (("front", front_image), ("side", side_image)):
        image.save(folder / f"{view}.png")
    photos = find_points(front_image, side_image, front_given=given_points(front), side_given=given_points(side))
    outputs = FitOutputs.beside(folder / "me.glb", None, ["front", "side"])
    session = Studio(face, photos, {"front": folder / "front.png", "side": folder / "side.png"}, outputs)
    server = StudioServer(session)
    server.start()
    yield session, server
    server.shutdown()
    server.server_close()


def fresh_page(browser, server):
    """The page loaded anew (its points as found), its first fit shown."""
    browser.errors.clear()
    browser.open(server.url + f"?size={SIZE[0]}x{SIZE[1]}", ready="window.studio.ready")
    browser.evaluate("window.studio.settled()")
    return browser


def mouse(page, kind: str, at: dict, buttons: int = 1) -> None:
    page.call("Input.dispatchMouseEvent", type=kind, x=at["x"], y=at["y"], button="left", buttons=buttons,
              clickCount=1)


def test_a_dragged_point_moves_the_head_and_save_writes_both(browser, studio):
    from fapplayer.face.io import load_face
    from fapplayer.web.preview import drag_maps, jacobian

    session, server = studio
    page = fresh_page(browser, server)
    start = session.start_points()
    before = session.fit(start)[0]  # the fit the page shows (the session keeps the newest)
    point = f"window.studio.featurePoint({json.dumps(POINT)})"
    assert page.evaluate("window.studio.fitted().generation") >= 1
    shown = np.array(page.evaluate(point))
    np.testing.assert_allclose(shown, before.face.feature_point(POINT), atol=1e-3)
    skin = np.array(page.evaluate("window.studio.vertices('skin')")).reshape(-1, 3)

    # Where the drag should take the point: the photo pair's own 3-D move for it.
    where = before.face.feature_point(POINT)
    j_front, j_side = jacobian(before.pair.front, where, 1e-3), jacobian(before.pair.side, where, 1e-3)
    expected = drag_maps(j_front, j_side)[0] @ np.array(DRAG)
    assert expected[1] < 0 and np.abs(expected[[0, 2]]).max() < 0.05 * abs(expected[1])  # down the photo is down

    # A real drag: press on the marker, move in steps, release (the page sees pointer events).
    u, v = start["front"][POINT]
    goal = [u + DRAG[0], v + DRAG[1]]
    a = page.evaluate(f"window.studio.client('front', {u}, {v})")
    b = page.evaluate(f"window.studio.client('front', {goal[0]}, {goal[1]})")
    mouse(page, "mouseMoved", a, 0)
    mouse(page, "mousePressed", a)
    for k in range(1, 6):
        mouse(page, "mouseMoved", {"x": a["x"] + (b["x"] - a["x"]) * k / 5, "y": a["y"] + (b["y"] - a["y"]) * k / 5})
    # Before the release the head followed: the point by its 3-D move, its neighbours in part, the
    # top of the head not (the neck below the chin follows it in part: no control holds it).
    assert page.evaluate(f"window.studio.points().front[{json.dumps(POINT)}]") == pytest.approx(goal, abs=0.05)
    np.testing.assert_allclose(np.array(page.evaluate(point)) - shown, expected, atol=0.02 * np.linalg.norm(expected))
    now = np.array(page.evaluate("window.studio.vertices('skin')")).reshape(-1, 3)
    distance = np.linalg.norm(skin - shown, axis=1)
    shift = np.linalg.norm(now - skin, axis=1)
    near, far = distance < 0.5, (distance > 8.0) & (skin[:, 1] > before.face.feature_point("9.3")[1])
    assert near.any() and shift[near].mean() > 0.5 * np.linalg.norm(expected)
    assert shift[far].max() < 0.05 * np.linalg.norm(expected)
    mouse(page, "mouseReleased", b, 0)

    # The fit of the moved points comes, and the head still follows (DFFD moves the residual).
    deadline = time.monotonic() + 300
    fitted = f"window.studio.fitted().points.front[{json.dumps(POINT)}]"
    while page.evaluate(fitted) != pytest.approx(goal, abs=0.05):
        assert time.monotonic() < deadline, "no fit of the dragged point arrived"
        page.evaluate("new Promise(r => setTimeout(r, 200))")
    page.evaluate("window.studio.settled()")
    refit = np.array(page.evaluate(point)) - shown
    assert refit @ expected > 0.7 * expected @ expected, (refit, expected)

    # Save (the button, clicked): the point files hold the moved point, the head and FDP its move.
    button = page.evaluate("(() => { const r = document.getElementById('save').getBoundingClientRect(); "
                           "return { x: r.x + r.width / 2, y: r.y + r.height / 2 }; })()")
    mouse(page, "mousePressed", button)
    mouse(page, "mouseReleased", button, 0)
    deadline = time.monotonic() + 300
    while "saved " not in page.evaluate("document.getElementById('status').textContent"):
        assert time.monotonic() < deadline, page.evaluate("document.getElementById('status').textContent")
        page.evaluate("new Promise(r => setTimeout(r, 200))")
    outputs = session.outputs
    saved = json.loads(outputs.points["front"].read_text())
    assert saved["landmarks"][POINT] == pytest.approx(goal, abs=0.01) and saved["confidence"][POINT] == "moved"
    for k, uv in start["front"].items():
        if k != POINT:
            assert saved["landmarks"][k] == pytest.approx(uv, abs=0.01) and saved["confidence"][k] == "given"
    side = json.loads(outputs.points["side"].read_text())["landmarks"]
    assert side == {k: pytest.approx(uv, abs=0.01) for k, uv in start["side"].items()}
    head = load_face(outputs.mesh)  # with the FDP saved beside it
    assert outputs.files()["--fdp-out"].is_file() and head.parts["skin"].texture is not None
    np.testing.assert_allclose(head.feature_point(POINT), shown + refit, atol=1e-3)
    # and only the head, its FDP and the point files were written, each whole
    written = sorted(p.name for p in outputs.mesh.parent.iterdir())
    assert written == ["front.png", "me.fdp.json", "me.front.json", "me.glb", "me.side.json", "side.png"], written
    assert page.errors == [], page.errors


def test_a_point_the_photo_lacked_is_added_by_dragging_the_heads_own_and_delete_removes_one(browser, studio):
    session, server = studio
    page = fresh_page(browser, server)
    page.evaluate("document.getElementById('prior').click()")  # the head's other points on the photos
    start = session.start_points()
    added = "5.3"  # a cheek point: on no photo, shown where the fit put it
    assert added not in start["side"] and added not in start["front"]
    u, v = page.evaluate(f"window.studio.landed('front', {json.dumps(added)})")
    a = page.evaluate(f"window.studio.client('front', {u}, {v})")
    under = f"document.elementFromPoint({a['x']}, {a['y']}).closest('.prior')"
    assert page.evaluate(f"{under} && {under}.dataset.id") == added
    mouse(page, "mouseMoved", a, 0)
    mouse(page, "mousePressed", a)
    mouse(page, "mouseMoved", {"x": a["x"] + 4, "y": a["y"] + 3})
    mouse(page, "mouseReleased", {"x": a["x"] + 4, "y": a["y"] + 3}, 0)
    placed = page.evaluate(f"window.studio.points().front[{json.dumps(added)}]")
    assert placed is not None and placed[0] > u and placed[1] > v
    # the selected point goes with Delete (the side photo's chin, say)
    page.evaluate("window.studio.select('side', '2.10')")
    page.call("Input.dispatchKeyEvent", type="keyDown", key="Delete", code="Delete", windowsVirtualKeyCode=46)
    page.call("Input.dispatchKeyEvent", type="keyUp", key="Delete", code="Delete", windowsVirtualKeyCode=46)
    assert "2.10" not in page.evaluate("window.studio.points().side")
    result = page.evaluate("window.studio.settled().then(() => window.studio.save())")
    assert result["moved"] == {"front": [added], "side": []}
    front = json.loads(session.outputs.points["front"].read_text())
    side = json.loads(session.outputs.points["side"].read_text())
    assert front["confidence"][added] == "added" and front["landmarks"][added] == pytest.approx(placed, abs=0.01)
    assert "2.10" not in side["landmarks"] and set(side["landmarks"]) == set(start["side"]) - {"2.10"}
    assert session.fit(page.evaluate("window.studio.points()"))[0].measured[added] == "front"
    assert page.errors == [], page.errors
