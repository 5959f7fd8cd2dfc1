"""A batch trusts nothing it is given and scales (issue 28, groups 8, 9, 10): manifests, batch.json,
--jobs/--threads, OUTDIR's links, faces' other files, BatchItem from Python, leftovers."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import source_env
from fapplayer.batch import BatchItem, render_many
from fapplayer.cli import main
from test_batch import write_streams

SIZE = (64, 48)


def one_error(argv, capsys) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, (code, err)
    return err


# ------------------------------------------------------------------------------------- manifests
def test_a_csv_with_an_unbalanced_quote_is_one_error_naming_its_line(tmp_path, capsys):
    write_streams(tmp_path, 2, 3)
    manifest = tmp_path / "m.csv"
    manifest.write_text('stream,output\ns0.fap,a.mp4\n"s1.fap,b.mp4\ns0.fap,c.mp4\n')
    err = one_error(["batch", manifest, "-o", tmp_path / "out"], capsys)
    assert err.startswith(f"error: {manifest}:3: ") and "quote" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name, text", [("m.csv", "stream\ns0.fap\0\n"),
                                        ("m.jsonl", '{"stream": ' + "[" * 100_000 + "]" * 100_000 + "}\n")])
def test_a_manifest_with_a_nul_byte_or_deep_json_is_one_error(tmp_path, capsys, name, text):
    write_streams(tmp_path, 1, 3)
    (tmp_path / name).write_text(text)
    one_error(["batch", tmp_path / name, "-o", tmp_path / "out"], capsys)


def test_a_relative_face_in_a_rows_options_is_the_manifests(tmp_path, monkeypatch):
    from fapplayer.cli.args import batch_items
    from fapplayer.cli.parser import build_parser

    folder = tmp_path / "m"
    write_streams(folder, 1, 3)
    (folder / "m.csv").write_text('stream,options\ns0.fap,"--face heads/me.obj --fdp heads/me.fdp.json"\n')
    monkeypatch.chdir(tmp_path)
    args = build_parser("batch").parse_args(["batch", str(folder / "m.csv"), "-o", "out", "--face", "cwd.obj"])
    item, = batch_items(args)
    assert (item.face, item.fdp) == (folder / "heads" / "me.obj", folder / "heads" / "me.fdp.json")
    assert item.manifest == folder / "m.csv"


# ------------------------------------------------------------------------------------- batch.json
@pytest.fixture(scope="module")
def one_done(tmp_path_factory):
    """A stream and the OUTDIR of its batch, done once for the tests that edit the report."""
    root = tmp_path_factory.mktemp("done")
    write_streams(root / "in", 1, 3)
    assert main(["batch", str(root / "in"), "-o", str(root / "out"), "--size", "64x48", "--quiet"]) == 0
    return root


@pytest.mark.parametrize("edit", ["deep", "int for a list", "not json"])
def test_a_hand_edited_report_is_set_aside_with_a_warning(one_done, tmp_path, capsys, edit):
    import shutil

    shutil.copytree(one_done, tmp_path, dirs_exist_ok=True)
    out = tmp_path / "out"
    argv = ["batch", str(tmp_path / "in"), "-o", str(out), "--size", "64x48", "--quiet"]
    report = out / "batch.json"
    data = json.loads(report.read_text())
    if edit == "deep":
        data["items"][0]["settings"] = json.loads("[" * 50 + "]" * 50)
        text = json.dumps(data).replace('"runner"', '"deep": ' + "[" * 100_000 + "]" * 100_000 + ', "runner"')
    elif edit == "int for a list":
        data["items"][0]["warnings"] = 5
        text = json.dumps(data)
    else:
        text = "{ this is not JSON"
    report.write_text(text)
    capsys.readouterr()
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert err.count("warning: ") == 1 and "set aside as batch.json.unreadable" in err, err
    assert (out / "batch.json.unreadable").read_text() == text
    assert json.loads(report.read_text())["items"][0]["status"] == "ok"  # rendered again


def test_the_report_costs_a_constant_amount_an_item(tmp_path, monkeypatch):
    """It was rewritten whole after every item: 10,000 items wrote 58 GB."""
    from fapplayer.batch import report as report_module
    from fapplayer.batch.report import BatchReport, ItemStatus, read_report

    written = []
    real = report_module.write_text
    monkeypatch.setattr(report_module, "write_text", lambda path, text, **kw: (written.append(len(text)), real(path, text, **kw))[1])
    n = 2000
    statuses = [ItemStatus(f"s{k}.fap", f"s{k}.mp4") for k in range(n)]
    report = BatchReport(tmp_path / "batch.json", {"scheduler": "test"}, statuses)
    report.start()
    one_record = written[0] / n
    for k, status in enumerate(statuses):
        status.status, status.frames = "ok", k
        report.done(status)
        if k == n // 2:  # killed half-way: the report and its journal hold every item done
            seen = read_report(tmp_path / "batch.json")
            assert all(seen[f"s{j}.mp4"]["status"] == "ok" for j in range(k + 1))
    report.finish("finished")
    assert sum(written) <= (report_module.COMPACT_SHARE + 3) * n * one_record  # not n * n
    assert not (tmp_path / ".batch.journal").exists()
    assert json.loads((tmp_path / "batch.json").read_text())["state"] == "finished"


def test_a_full_disk_mid_batch_is_one_error_and_the_report_does_not_say_running(tmp_path, monkeypatch, capsys):
    from fapplayer.batch import report as report_module

    write_streams(tmp_path / "in", 2, 3)
    real_open = open

    def full_journal(path, *args, **kwargs):
        if str(path).endswith(report_module.JOURNAL_NAME):
            raise OSError(28, "No space left on device")
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(report_module, "open", full_journal, raising=False)
    err = one_error(["batch", tmp_path / "in", "-o", tmp_path / "out", "--size", "64x48", "--jobs", "1", "--quiet"], capsys)
    assert "No space left on device" in err
    assert json.loads((tmp_path / "out" / "batch.json").read_text())["state"] == "stopped"


def test_a_report_that_cannot_be_written_at_the_end_does_not_say_running(tmp_path, monkeypatch):
    from fapplayer.batch import report as report_module
    from fapplayer.batch.report import BatchReport, ItemStatus

    statuses = [ItemStatus("s.fap", "s.mp4")]
    report = BatchReport(tmp_path / "batch.json", {}, statuses)
    report.start()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report_module, "write_text", full_disk)
    with pytest.raises(OSError):
        report.finish("finished")
    assert json.loads((tmp_path / "batch.json").read_text())["state"] == "stopped"


# ------------------------------------------------------------------------------------- the split
@pytest.mark.parametrize("option", [["--jobs", "0"], ["--jobs", "-2"], ["--threads", "0"], ["--threads", "100000"]])
def test_jobs_and_threads_are_checked(tmp_path, capsys, option):
    write_streams(tmp_path, 1, 3)
    err = one_error(["batch", tmp_path / "s0.fap", "-o", tmp_path / "out", *option], capsys)
    assert option[0] in err


def test_too_many_workers_for_the_memory_are_warned_of():
    from fapplayer.batch.run import split_warnings

    notes = split_warnings(12, 1, cores=2, available=3 << 30)
    assert any("12 workers need about 5.3 GiB" in n for n in notes), notes
    assert any("on 2 cores" in n for n in notes)
    assert split_warnings(1, 2, cores=2, available=8 << 30) == []


# ------------------------------------------------------------------------------------- OUTDIR
def test_a_linked_subfolder_of_outdir_is_refused_and_no_lock_file_is_left(tmp_path, capsys):
    write_streams(tmp_path / "in" / "sub", 1, 3)
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "sub").symlink_to(elsewhere)
    (out / ".batch.lock").symlink_to(tmp_path / "nowhere" / "lock")  # dangling: never followed
    one_error(["batch", tmp_path / "in", "-o", out], capsys)
    assert list(elsewhere.iterdir()) == [] and not (tmp_path / "nowhere").exists()
    (out / "sub").unlink()
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--size", "64x48", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".batch.lock", "batch.json", "sub"]  # the user's link kept
    assert not (tmp_path / "nowhere").exists()


def test_batch_items_from_python_take_strings_and_outputs_stay_in_outdir(tmp_path, monkeypatch):
    streams = write_streams(tmp_path / "in", 2, 3)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    statuses = render_many([BatchItem(str(streams[0]), "a.mp4", size=SIZE),
                            BatchItem(str(streams[1]), "deep/b.mp4", size=SIZE)], out, jobs=1, progress=False)
    assert [s.status for s in statuses] == ["ok", "ok"]
    assert (out / "a.mp4").is_file() and (out / "deep" / "b.mp4").is_file()
    assert not (tmp_path / "a.mp4").exists() and not (tmp_path / "deep").exists()
    with pytest.raises(Exception, match="outside OUTDIR"):
        render_many([BatchItem(streams[0], tmp_path / "elsewhere.mp4", size=SIZE)], out, progress=False)


UNGUARDED = """
from fapplayer.batch import BatchItem, render_many
import sys
try:
    render_many([BatchItem(sys.argv[1], "a.mp4", size=(64, 48))], sys.argv[2], jobs=1, progress=False)
except Exception as exc:
    print("error:", exc)
"""


def test_a_script_without_the_main_guard_is_told_why_its_workers_die(tmp_path):
    streams = write_streams(tmp_path / "in", 1, 3)
    script = tmp_path / "script.py"
    script.write_text(UNGUARDED)
    r = subprocess.run([sys.executable, str(script), str(streams[0]), str(tmp_path / "out")], env=source_env(),
                       capture_output=True, text=True, timeout=300)
    assert '__name__ == "__main__"' in r.stdout, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr


# ------------------------------------------------------------------------------------- resume
def test_resume_sees_a_faces_texture_change(tmp_path, capsys):
    import shutil
    import time

    from fapplayer.face.io import write_face
    from fapplayer.heads.symmetric import symmetric_head

    write_face(symmetric_head(), tmp_path / "head" / "me.obj")
    write_streams(tmp_path / "in", 1, 3)
    out = tmp_path / "out"
    argv = ["batch", str(tmp_path / "in"), "-o", str(out), "--face", str(tmp_path / "head" / "me.obj"),
            "--size", "64x48", "--quiet"]

    def statuses():
        assert main(argv) == 0, capsys.readouterr().err
        return [i["status"] for i in json.loads((out / "batch.json").read_text())["items"]]

    assert statuses() == ["ok"]
    assert statuses() == ["skipped"]
    texture = tmp_path / "head" / "me_0.png"
    time.sleep(0.01)
    shutil.copy(texture, tmp_path / "t.png")
    os.replace(tmp_path / "t.png", texture)  # the same picture, a new file: its time changed
    assert statuses() == ["ok"]
    (tmp_path / "head" / "me.fdp.json").rename(tmp_path / "head" / "me.fdp")  # the FDP looked for first is gone
    assert statuses() == ["ok"]


def test_a_local_dask_cluster_leaves_no_scratch_space(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    monkeypatch.setattr(tempfile, "tempdir", None)  # read TMPDIR again
    streams = write_streams(tmp_path / "in", 1, 3)
    out = tmp_path / "out"
    statuses = render_many([BatchItem(streams[0], out / "s0.mp4", size=SIZE)], out, scheduler="local", jobs=1,
                           progress=False)
    assert [s.status for s in statuses] == ["ok"]
    assert list(scratch.iterdir()) == []  # no dask-scratch-space
    assert sorted(p.name for p in out.iterdir()) == ["batch.json", "s0.mp4"]
