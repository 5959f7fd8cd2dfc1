"""`fapplayer batch` / `render_many`: the same videos as `play`, failures alone, resume, retries, no partial files."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fapplayer.partials import parse_partial
from fapplayer.batch import BatchItem, audio_beside, render_many
from fapplayer.cli import main
from fapplayer.output.probe import probe_video
from fapplayer.play.player import play
from fapplayer.stream import FapStream, write_fap

SIZE = (160, 120)


def jaw_stream(frames: int, k: int) -> FapStream:
    """A stream of its own per k: the jaw opens to a different depth, the head turns, one eye closes on odd k."""
    values = np.zeros((frames, 68))
    mask = np.zeros((frames, 68), bool)
    values[:, 2] = np.round(np.linspace(0, 300 + 60 * k, frames))
    values[:, 18] = np.round(np.linspace(0, 900, frames)) * (k % 2)
    values[:, 48] = np.round(4000 * np.sin(np.arange(frames) / 4.0 + k))
    mask[:, [2, 18, 48]] = True
    return FapStream.from_values(values, mask=mask, fps=25.0, name=f"test{k}")


def write_streams(folder: Path, n: int, frames: int) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        write_fap(jaw_stream(frames, k), folder / f"s{k}.fap")
        paths.append(folder / f"s{k}.fap")
    return paths


def items_for(streams: list[Path], outdir: Path) -> list[BatchItem]:
    return [BatchItem(s, outdir / (s.stem + ".mp4"), audio_beside(s), size=SIZE) for s in streams]


def write_wav(path: Path, seconds: float) -> None:
    import wave

    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        tone = (3000 * np.sin(np.arange(int(16000 * seconds)) * 2 * np.pi * 440 / 16000)).astype("<i2")
        w.writeframes(tone.tobytes())


def partials(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if ".partial-" in p.name]


def report(outdir: Path) -> dict:
    return json.loads((outdir / "batch.json").read_text())


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """Six streams (the last with its .wav beside it) and a broken one, and the videos of six sequential `play` runs."""
    root = tmp_path_factory.mktemp("corpus")
    streams = write_streams(root / "streams", 6, 10)
    write_wav(streams[5].with_suffix(".wav"), 0.4)
    broken = root / "streams" / "broken.fap"
    broken.write_text("2.1 broken 25 2\n" + " ".join(["1"] * 68) + "\n0 1 2 3\n")
    sequential = {}
    for s in streams:
        out = root / "sequential" / (s.stem + ".mp4")
        play(s, out, size=SIZE, audio=audio_beside(s), progress=False)
        sequential[s.stem] = out.read_bytes()
    return root, streams, broken, sequential


def test_local_pool_gives_the_videos_of_play_and_a_broken_stream_fails_alone(corpus, tmp_path):
    root, streams, broken, sequential = corpus
    out = tmp_path / "out"
    statuses = render_many(items_for(streams + [broken], out), out, jobs=2, progress=False)
    assert [s.status for s in statuses] == ["ok"] * 6 + ["failed"]
    for s in streams:
        assert (out / (s.stem + ".mp4")).read_bytes() == sequential[s.stem]
    assert statuses[-1].error.startswith(f"{broken}:3: ")  # file, line, reason: one line
    assert "\n" not in statuses[-1].error
    assert not (out / "broken.mp4").exists()
    data = report(out)
    assert data["state"] == "finished" and data["counts"] == {"ok": 6, "failed": 1, "skipped": 0, "pending": 0}
    assert data["items"][0]["frames"] == 10 and data["items"][0]["attempts"] == 1
    assert probe_video(out / "s5.mp4").has_audio and not probe_video(out / "s4.mp4").has_audio

    # Rerun: complete videos are checked and skipped; a cut-short one, a missing one and one
    # whose options changed are redone.
    cut = out / "s1.mp4"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    (out / "s4.mp4").unlink()
    items = items_for(streams, out)
    items[0] = BatchItem(streams[0], out / "s0.mp4", size=(96, 64))
    statuses = render_many(items, out, jobs=1, progress=False)
    assert [s.status for s in statuses] == ["ok", "ok", "skipped", "skipped", "ok", "skipped"]
    assert cut.read_bytes() == sequential["s1"]
    assert (out / "s4.mp4").read_bytes() == sequential["s4"]
    assert probe_video(out / "s0.mp4").width == 96
    # --force redoes what is complete.
    before = (out / "s2.mp4").stat().st_mtime_ns
    assert [s.status for s in render_many(items_for(streams[2:3], out), out, jobs=1, force=True,
                                           progress=False)] == ["ok"]
    assert (out / "s2.mp4").stat().st_mtime_ns != before and (out / "s2.mp4").read_bytes() == sequential["s2"]
    assert not partials(out)


def test_local_cluster_gives_the_videos_of_play(corpus, tmp_path):
    pytest.importorskip("distributed")
    root, streams, broken, sequential = corpus
    out = tmp_path / "out"
    statuses = render_many(items_for(streams + [broken], out), out, jobs=2, scheduler="local", progress=False)
    assert [s.status for s in statuses] == ["ok"] * 6 + ["failed"]
    for s in streams:
        assert (out / (s.stem + ".mp4")).read_bytes() == sequential[s.stem]
    assert report(out)["runner"]["outputs"] == "written by the workers into OUTDIR"
    assert not partials(out)


def test_sigterm_stops_a_batch_run_from_python_as_ctrl_c_does(tmp_path):
    """render_many installs the stop handlers itself (stopping.watch) when no command line did."""
    import threading

    from fapplayer.batch import BatchInterrupted

    streams = write_streams(tmp_path / "in", 4, 40)
    out = tmp_path / "out"

    def stop_after_the_first_item():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if (out / "batch.json").exists() and report(out)["counts"]["ok"] >= 1:
                os.kill(os.getpid(), signal.SIGTERM)
                return
            time.sleep(0.01)

    before = signal.getsignal(signal.SIGTERM)
    threading.Thread(target=stop_after_the_first_item, daemon=True).start()
    with pytest.raises(BatchInterrupted):
        render_many(items_for(streams, out), out, jobs=1, progress=False)
    assert signal.getsignal(signal.SIGTERM) is before
    data = report(out)
    assert data["state"] == "interrupted" and 1 <= data["counts"]["ok"] < 4
    assert not partials(out)


def test_a_dask_worker_killed_mid_item_is_retried_and_its_attempts_counted(tmp_path):
    pytest.importorskip("distributed")
    import threading

    streams = write_streams(tmp_path / "in", 3, 40)
    out = tmp_path / "out"
    killed: list[int] = []

    def kill_the_first_items_worker():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            for p in partials(out) if out.exists() else []:
                if p.startswith(".s0.partial-"):
                    killed.append(parse_partial(p).pid)  # the Dask worker writing s0
                    os.kill(killed[0], signal.SIGKILL)
                    return
            time.sleep(0.01)

    watcher = threading.Thread(target=kill_the_first_items_worker, daemon=True)
    watcher.start()
    statuses = render_many(items_for(streams, out), out, jobs=2, scheduler="local", progress=False)
    watcher.join()
    assert killed
    assert [(s.status, s.attempts) for s in statuses] == [("ok", 2), ("ok", 1), ("ok", 1)]
    assert [i["attempts"] for i in report(out)["items"]] == [2, 1, 1]
    assert not partials(out)


def test_a_worker_that_does_not_share_outdir_sends_the_video_back(corpus, tmp_path):
    from fapplayer.batch.worker import Job, render_job
    from fapplayer.options import DEFAULT_BACKGROUND

    root, streams, broken, sequential = corpus
    job = Job(0, Path("/elsewhere/s3.fap"), Path("/elsewhere/out/s3.mp4"), None, None, None, SIZE, "front",
              DEFAULT_BACKGROUND, None, stream_data=streams[3].read_bytes())
    status = render_job(job)
    assert status["status"] == "ok" and status["video"] == sequential["s3"]
    assert not Path("/elsewhere").exists()


def test_a_stream_rewritten_after_the_plan_is_not_rendered(corpus, tmp_path):
    """The report records the hash of the bytes planned: the worker renders those or none."""
    import hashlib

    from fapplayer.batch.worker import Job, render_job
    from fapplayer.options import DEFAULT_BACKGROUND

    stream = tmp_path / "s.fap"
    planned = corpus[1][0].read_bytes()
    stream.write_bytes(planned)
    job = Job(0, stream, tmp_path / "s.mp4", None, None, None, SIZE, "front", DEFAULT_BACKGROUND, None,
              stream_sha256=hashlib.sha256(planned).hexdigest())
    stream.write_bytes(corpus[1][1].read_bytes())  # rewritten between the plan and the render
    status = render_job(job)
    assert status["status"] == "failed" and "changed since the batch read it" in status["error"], status
    assert not (tmp_path / "s.mp4").exists()
    stream.write_bytes(planned)
    assert render_job(job)["status"] == "ok"


def test_a_worker_keeps_its_renderer_between_jobs_and_threads(corpus, tmp_path, monkeypatch):
    import threading

    from fapplayer.batch import worker
    from fapplayer.options import DEFAULT_BACKGROUND
    from fapplayer.render import Renderer

    root, streams, broken, sequential = corpus
    worker.drop_renderer()
    built = []
    init = Renderer.__init__
    monkeypatch.setattr(Renderer, "__init__", lambda self, *a, **k: (built.append(1), init(self, *a, **k))[1])

    def job(k: int, stream: Path) -> dict:
        return worker.render_job(worker.Job(k, stream, tmp_path / f"{stream.stem}.mp4", None, None, None, SIZE,
                                            "front", DEFAULT_BACKGROUND, None))

    statuses = [job(0, streams[0]), job(1, broken), job(2, streams[1])]
    other = []  # a Dask worker runs its tasks in threads: the kept context moves between them
    thread = threading.Thread(target=lambda: other.append(job(3, streams[2])))
    thread.start()
    thread.join()
    assert [s["status"] for s in statuses + other] == ["ok", "failed", "ok", "ok"]
    for s in streams[:3]:  # the same videos as plays with a renderer of their own
        assert (tmp_path / f"{s.stem}.mp4").read_bytes() == sequential[s.stem], s.stem
    assert len(built) == 1  # a broken stream is a bad input: the renderer is kept through it
    other_size = worker.Job(4, streams[3], tmp_path / "big.mp4", None, None, None, (SIZE[0] * 2, SIZE[1] * 2),
                            "front", DEFAULT_BACKGROUND, None)
    assert worker.render_job(other_size)["status"] == "ok" and len(built) == 2  # another size: a new renderer
    worker.drop_renderer()


def batch_process(*args) -> subprocess.Popen:
    """`fapplayer batch` in its own session, as from a terminal (Ctrl-C reaches its process group)."""
    return subprocess.Popen([sys.executable, "-m", "fapplayer", "batch", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def test_killed_worker_is_retried_and_interrupted_batch_resumes(tmp_path):
    """One run (to keep the suite short): a worker killed mid-item, then Ctrl-C, then the rerun."""
    streams = write_streams(tmp_path / "in", 4, 40)
    out = tmp_path / "out"
    proc = batch_process(tmp_path / "in", "-o", out, "--size", "160x120", "--jobs", "1")
    killed, seen = None, []
    deadline = time.monotonic() + 240
    while proc.poll() is None and time.monotonic() < deadline:
        if killed is None:
            for p in partials(out) if out.exists() else []:
                if p.startswith(".s0.partial-"):
                    killed = parse_partial(p).pid  # the worker writing s0
                    os.kill(killed, signal.SIGKILL)
        if (out / "batch.json").exists():
            data = report(out)  # valid JSON at every moment: it is replaced, never rewritten in place
            seen.append(data["counts"]["ok"])
            if data["counts"]["ok"] >= 2:
                os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C at a terminal
                break
        time.sleep(0.01)
    _, err = proc.communicate(timeout=60)
    assert killed is not None
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not partials(out)
    data = report(out)
    assert data["state"] == "interrupted" and seen == sorted(seen)
    items = {i["stream"]: i for i in data["items"]}
    first = items[str(streams[0])]
    assert (first["status"], first["attempts"]) == ("ok", 2)  # the killed worker's item, done again
    assert not first["worker"].endswith(f":{killed}")
    done = {k for k, i in items.items() if i["status"] == "ok"}
    assert 2 <= len(done) < 4 and all(i["status"] in ("ok", "pending") for i in items.values())

    r = subprocess.run([sys.executable, "-m", "fapplayer", "batch", str(tmp_path / "in"), "-o", str(out),
                        "--size", "160x120", "--jobs", "1", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    again = report(out)["items"]
    assert {i["stream"] for i in again if i["status"] == "skipped"} == done
    assert {i["stream"] for i in again if i["status"] == "ok"} == {str(s) for s in streams} - done
    assert all(probe_video(out / f"s{k}.mp4").frames == 40 for k in range(4))
    assert not partials(out)


# ---------------------------------------------------------------------------- inputs, manifests, checks
def run_cli(*args) -> int:
    return main(["batch", *map(str, args)])


def test_inputs_folders_globs_and_the_wav_beside_a_stream(tmp_path):
    from fapplayer.cli.args import batch_items
    from fapplayer.cli.parser import build_parser

    write_streams(tmp_path / "a", 2, 3)
    write_streams(tmp_path / "b" / "deep", 1, 3)
    (tmp_path / "a" / "s1.wav").write_bytes(b"RIFF")
    args = build_parser().parse_args(["batch", str(tmp_path / "a"), str(tmp_path / "b"), "-o", str(tmp_path / "o")])
    items = batch_items(args)
    assert [i.output.relative_to(tmp_path / "o").as_posix() for i in items] == ["s0.mp4", "s1.mp4", "deep/s0.mp4"]
    assert [i.audio for i in items] == [None, tmp_path / "a" / "s1.wav", None]
    args = build_parser().parse_args(["batch", str(tmp_path / "*" / "s0.fap"), "-o", str(tmp_path / "o")])
    assert [i.stream for i in batch_items(args)] == [tmp_path / "a" / "s0.fap"]


def test_manifest_csv_and_json_lines(tmp_path):
    from fapplayer.cli.args import batch_items
    from fapplayer.cli.parser import build_parser

    write_streams(tmp_path, 2, 3)
    (tmp_path / "s0.wav").write_bytes(b"RIFF")
    (tmp_path / "list.csv").write_text("stream,audio,output,options\ns0.fap,,first.mp4,--size 320x240 --view profile\n"
                                       "s1.fap,none,,\n")
    (tmp_path / "list.jsonl").write_text('{"stream": "s0.fap", "audio": "none", "options": {"fps": 50}}\n')
    args = build_parser().parse_args(["batch", str(tmp_path / "list.csv"), str(tmp_path / "list.jsonl"), "-o",
                                      str(tmp_path / "o"), "--size", "160x120"])
    a, b, c = batch_items(args)
    assert (a.output.name, a.audio, a.size, a.view) == ("first.mp4", tmp_path / "s0.wav", (320, 240), "profile")
    assert (b.output.name, b.audio, b.size, b.view) == ("s1.mp4", None, (160, 120), "front")
    assert (c.output.name, c.audio, c.fps) == ("s0.mp4", None, 50.0)


@pytest.mark.parametrize("name, text, where, words", [
    ("m.csv", "stream,colour\ns0.fap,red\n", ":1: ", "unknown column 'colour'"),
    ("m.csv", "stream,options\ns0.fap,--size big\n", ":2: ", "bad size 'big'"),
    ("m.csv", "stream,output\ns0.fap,../up.mp4\n", ":2: ", "inside OUTDIR"),
    ("m.jsonl", '{"stream": "s0.fap"}\n[1]\n', ":2: ", "expected a JSON object"),
    ("m.jsonl", '{"stream": "s0.fap", "options": "--nope"}\n', ":1: ", "unrecognized arguments: --nope"),
])
def test_bad_manifest_is_one_line_with_file_and_line(tmp_path, capsys, name, text, where, words):
    (tmp_path / name).write_text(text)
    assert run_cli(tmp_path / name, "-o", tmp_path / "o") == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path / name}{where}") and words in err and err.count("\n") == 1


def test_outputs_never_overwrite_inputs_or_each_other(tmp_path, capsys):
    write_streams(tmp_path / "a", 1, 3)
    write_streams(tmp_path / "b", 1, 3)
    assert run_cli(tmp_path / "a" / "s0.fap", tmp_path / "b" / "s0.fap", "-o", tmp_path / "o") == 2
    assert "two streams would write this file" in capsys.readouterr().err
    (tmp_path / "a" / "sound.mp4").write_bytes(b"sound")  # audio may come in an mp4
    (tmp_path / "m.csv").write_text("stream,audio,output\na/s0.fap,a/sound.mp4,a/sound.mp4\n")
    assert run_cli(tmp_path / "m.csv", "-o", tmp_path) == 2
    assert "output would overwrite the input" in capsys.readouterr().err
    assert (tmp_path / "a" / "sound.mp4").read_bytes() == b"sound"


def test_scheduler_without_dask_names_the_extra(tmp_path, capsys, monkeypatch):
    write_streams(tmp_path, 1, 3)
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the extra were not installed
    assert run_cli(tmp_path / "s0.fap", "-o", tmp_path / "o", "--scheduler", "local") == 2
    assert "pip install 'fapplayer[cluster]'" in capsys.readouterr().err


def test_split_of_cores():
    from fapplayer.batch import choose_split

    assert choose_split(2) == (1, 2)
    assert choose_split(32) == (16, 2)
    assert choose_split(3) == (1, 2)
    assert choose_split(2, jobs=2) == (2, 1)
    assert choose_split(8, threads=4) == (2, 4)
    assert choose_split(1) == (1, 1)


def test_probe_finds_a_cut_video(tmp_path):
    out = tmp_path / "v.mp4"
    play(jaw_stream(12, 0), out, size=SIZE, progress=False)
    whole = probe_video(out)
    assert (whole.frames, whole.width, whole.height, whole.has_audio, whole.damaged) == (12, 160, 120, False, False)
    out.write_bytes(out.read_bytes()[: out.stat().st_size * 2 // 3])
    cut = probe_video(out)
    assert cut is None or cut.frames < 12 or cut.damaged
    out.write_bytes(b"not a video")
    assert probe_video(out) is None
