"""The viewer in a real browser (headless Chromium on software WebGL): the page shows the
Animator's vertices, looks like the offline render, follows the audio clock, plays a dropped
.fap with Python's values, and works as one file opened from disk. Skipped, saying why, where
Chromium is absent (`make setup` installs Debian's chromium)."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

from chromium import start_chromium
from conftest import shared_path

LIMIT_CM = 0.3  # 3 mm on the built-in head (cm)
SIZE = (640, 480)


@pytest.fixture(scope="module")
def browser():
    chromium = start_chromium(SIZE)
    yield chromium
    chromium.close()


@pytest.fixture(scope="module")
def anger():
    from fapplayer import read_fap

    return read_fap(shared_path("streams", "xface_anger.fap"))


@pytest.fixture(scope="module")
def server(face_and_animator, anger):
    from fapplayer.web.server import Viewer, ViewServer

    viewer = Viewer(animator=face_and_animator[1], stream=anger, audio=shared_path("streams", "xface_sample.wav"))
    srv = ViewServer(viewer)
    srv.anger_scene = viewer.scene  # a dropped stream replaces the scene: each test starts from this one
    srv.start()
    yield srv
    srv.shutdown()
    srv.server_close()


@pytest.fixture()
def page(browser, server):
    browser.errors.clear()
    server.viewer.scene = server.anger_scene
    browser.open(server.url + f"?size={SIZE[0]}x{SIZE[1]}")
    yield browser
    assert browser.errors == [], browser.errors


def page_vertices(page, name: str) -> np.ndarray:
    return np.asarray(page.evaluate(f"window.fapplayer.vertices({json.dumps(name)})"), float).reshape(-1, 3)


def assert_page_matches(page, animator, stream, frames,
                        parts=("skin", "lower_teeth", "l_sclera", "tongue", "l_lashes")) -> None:
    """At each frame's time the page's vertices (read back from three.js) are within 3 mm of the Animator's."""
    times = stream.frame_times()
    for pose in animator.frames(stream, only=frames):
        k = int(np.searchsorted(times, pose.time))
        assert page.evaluate(f"window.fapplayer.show({float(pose.time)!r})") == k
        for name in parts:
            miss = np.linalg.norm(page_vertices(page, name) - pose.parts[name], axis=1).max()
            assert miss <= LIMIT_CM, f"{name} in frame {k}: {10 * miss:.2f} mm off"


def test_page_shows_the_animators_vertices(page, face_and_animator, anger):
    assert_page_matches(page, face_and_animator[1], anger, [0, 20, 45, 60, 107])


def test_three_shows_frame_k_at_exactly_k_over_fps(page, server, anger):
    # three's own STEP sampling of the file's float32 key times, at every frame's time: the
    # morph weights it sets are frame k's, not frame k - 1's (adjacent frames differ here).
    from fapplayer.export.gltf import read_glb

    glb = read_glb(server.viewer.scene)
    anim = glb.json["animations"][0]
    skin = next(i for i, n in enumerate(glb.json["nodes"]) if n.get("name") == "skin")
    channel = next(c for c in anim["channels"] if c["target"] == {"node": skin, "path": "weights"})
    sampler = anim["samplers"][channel["sampler"]]
    weights = glb.accessor(sampler["output"]).reshape(len(glb.accessor(sampler["input"])), -1)
    shown = page.evaluate(f"""(() => {{ const out = [];
        for (let k = 0; k < {anger.n_frames}; k++) {{
            window.fapplayer.show(k / {anger.fps});
            out.push(window.fapplayer.weights('skin'));
        }}
        return out; }})()""")
    shown = np.asarray(shown, np.float32)
    assert np.all(np.any(weights[1:anger.n_frames] != weights[:anger.n_frames - 1], axis=1))
    np.testing.assert_array_equal(shown, weights[:anger.n_frames])


def test_a_frame_looks_like_the_offline_render(page, face_and_animator, anger):
    from fapplayer.output.compare import compare_images
    from fapplayer.render import Renderer

    face, animator = face_and_animator
    k = 60  # mouth open, head turned
    pose = next(animator.frames(anger, only=[k]))
    with Renderer(face, SIZE, view="front") as renderer:
        offline = np.array(renderer.render(pose.parts))
    page.evaluate(f"window.fapplayer.show({float(pose.time)!r})")
    shown = page.screenshot()
    assert shown.shape == offline.shape
    result = compare_images(offline, shown)
    assert result.ssim >= 0.97, result.summary()
    # And it is the frame: the neutral face scores clearly lower against it.
    page.evaluate("window.fapplayer.show(0)")
    assert compare_images(offline, page.screenshot()).ssim < result.ssim


def test_the_frame_shown_is_the_audio_clocks(page, face_and_animator, anger):
    animator = face_and_animator[1]
    keys = anger.frame_times()
    # Seek the audio itself (as its own controls would) and let the page draw.
    for t in (0.52, 1.0 + 1e-3, 2.48, 3.7):
        page.evaluate(f"window.fapplayer.audio.currentTime = {t}")
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        state = page.evaluate("window.fapplayer.state")
        k = int(np.searchsorted(keys, state["audioTime"], side="right")) - 1
        assert state["audioTime"] == pytest.approx(t, abs=1e-3) and state["frame"] == k
        pose = next(animator.frames(anger, only=[k]))
        miss = np.linalg.norm(page_vertices(page, "skin") - pose.parts["skin"], axis=1).max()
        assert miss <= LIMIT_CM, f"frame {k} at {t} s: {10 * miss:.2f} mm"
    # Playing: the frame drawn follows the clock (at most a few display frames behind it).
    assert page.evaluate("window.fapplayer.setTime(0), window.fapplayer.play().then(() => 'playing')") == "playing"
    seen = []
    for _ in range(8):
        time.sleep(0.25)
        state = page.evaluate("[window.fapplayer.state, window.fapplayer.audio.currentTime]")
        seen.append(state)
    page.evaluate("window.fapplayer.pause()")
    for drawn, clock in seen:
        assert drawn["frame"] == int(np.searchsorted(keys, drawn["audioTime"], side="right")) - 1
        assert 0.0 <= clock - drawn["audioTime"] < 0.5
    assert seen[-1][1] - seen[0][1] > 1.0  # the audio did play


@pytest.mark.parametrize("name", ["crystal_basic_emotion.fap", "greta_au_interpolation_2.fap", "vreng_eyes.fap"])
def test_a_dropped_stream_plays_with_pythons_values(name, page, face_and_animator):
    # The page hands a dropped .fap to the server, which reads it with read_fap: float values,
    # 69 mask flags, frame numbers from 1, whatever dialect Python reads.
    from fapplayer import read_fap

    path = shared_path("streams", name)
    data = list(path.read_bytes())
    page.evaluate(f"""(async () => {{
        const file = new File([new Uint8Array({json.dumps(data)})], {json.dumps(name)});
        const dt = new DataTransfer(); dt.items.add(file);
        window.dispatchEvent(new DragEvent('drop', {{ dataTransfer: dt, cancelable: true }}));
        const arrived = () => window.fapplayer.face.stream && window.fapplayer.face.stream.source === {json.dumps(name)};
        for (let i = 0; i < 600 && !arrived(); i++) await new Promise(r => setTimeout(r, 50));
    }})()""")
    stream = read_fap(path)
    assert page.evaluate("window.fapplayer.face.stream.frames") == stream.n_frames
    frames = sorted({0, stream.n_frames // 2, stream.n_frames - 1})
    assert_page_matches(page, face_and_animator[1], stream, frames, parts=("skin", "l_eye_socket", "lower_teeth"))


def test_a_dropped_sound_becomes_the_clock(page):
    wav = shared_path("streams", "xface_sample.wav")
    before = page.evaluate("window.fapplayer.audio.src")  # the server's sound, held as a blob
    page.evaluate(f"""(async () => {{
        const bytes = new Uint8Array({json.dumps(list(wav.read_bytes()))});
        const file = new File([bytes], 'dropped.wav', {{ type: 'audio/wav' }});
        const dt = new DataTransfer(); dt.items.add(file);
        window.dispatchEvent(new DragEvent('drop', {{ dataTransfer: dt, cancelable: true }}));
        const audio = window.fapplayer.audio;
        for (let i = 0; i < 400 && (audio.src === {json.dumps(before)} || audio.readyState < 1); i++)
            await new Promise(r => setTimeout(r, 50));
    }})()""")
    assert page.evaluate("window.fapplayer.audio.src") != before
    assert page.evaluate("window.fapplayer.audio.duration") == pytest.approx(4.29, abs=0.05)
    page.evaluate("window.fapplayer.audio.currentTime = 2.0")
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    assert page.evaluate("window.fapplayer.state.audioTime") == pytest.approx(2.0, abs=1e-3)


def test_a_dropped_bad_stream_is_one_error_line_and_the_scene_stays(page):
    before = page.evaluate("window.fapplayer.face.stream.frames")
    message = page.evaluate("""window.fapplayer
        .loadStream(new TextEncoder().encode('2.1 x 25 1\\n1 1 1\\n0 1'), 'bad.fap')
        .then(() => 'loaded', e => e.message)""")
    assert message.startswith("error: bad.fap:") and "\n" not in message.strip(), message
    assert page.evaluate("window.fapplayer.face.stream.frames") == before


def test_the_self_contained_file_opens_from_disk(browser, tmp_path, face_and_animator):
    from fapplayer import read_fap
    from fapplayer.export.animation import rig_for
    from fapplayer.web.page import write_page

    stream = read_fap(shared_path("streams", "xface_test.fap"))
    out, _ = write_page(tmp_path / "view.html", stream, audio=shared_path("streams", "xface_sample.wav"),
                        rig=rig_for(animator=face_and_animator[1]))
    browser.errors.clear()
    browser.open(out.as_uri() + f"?size={SIZE[0]}x{SIZE[1]}")
    assert browser.evaluate("window.fapplayer.audio.duration") > 1.0  # the embedded sound plays
    assert_page_matches(browser, face_and_animator[1], stream, [0, 30], parts=("skin", "lower_teeth"))
    message = browser.evaluate(
        "window.fapplayer.loadStream(new Uint8Array(4), 'x.fap').then(() => 'loaded', e => e.message)")
    assert "fapplayer view" in message  # reading a .fap needs the server, and the page says so
    assert browser.errors == []
