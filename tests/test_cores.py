"""The helpers of `play` (pose thread, writer thread, ffmpeg) run on one core; the drawing thread stays free."""
from __future__ import annotations

import os
import time
from types import SimpleNamespace

import numpy as np
import pytest

from fapplayer.cores import helper_core, run_on_helper_core, usable_core_count
from fapplayer.output.video import open_writer
from fapplayer.play.player import PosesAhead

pytestmark = pytest.mark.skipif(helper_core() is None,
                                reason="needs CPU affinity (Linux) and at least two cores to pin helpers to one")


def affinity_of(native_id: int, expected: set[int], seconds: float = 5.0) -> set[int]:
    """The thread's affinity once it has set itself up (it pins itself when it starts)."""
    deadline = time.monotonic() + seconds
    while True:
        cores = os.sched_getaffinity(native_id)
        if cores == expected or time.monotonic() > deadline:
            return cores
        time.sleep(0.01)


def test_helpers_take_the_last_allowed_core_and_are_not_pinned_on_one_core():
    mine = os.sched_getaffinity(0)
    assert helper_core() == {max(mine)}
    try:
        # As under `taskset -c N`: the only core allowed is shared, not pinned to.
        os.sched_setaffinity(0, {min(mine)})
        assert helper_core() is None
        run_on_helper_core()
        assert os.sched_getaffinity(0) == {min(mine)}
        os.sched_setaffinity(0, {min(mine), max(mine)})
        assert helper_core() == {max(mine)}
    finally:
        os.sched_setaffinity(0, mine)


def test_mp4_writer_thread_and_ffmpeg_run_on_the_helper_core(tmp_path):
    mine = os.sched_getaffinity(0)
    with open_writer(tmp_path / "a.mp4", (64, 48), 25.0) as writer:
        writer.write(np.zeros((48, 64, 3), np.uint8), 2)
        assert affinity_of(writer.thread_id, helper_core()) == helper_core()
        assert os.sched_getaffinity(writer.encoder_pid) == helper_core()
        # niced from the parent after the spawn (no preexec_fn, which is unsafe with threads)
        assert os.getpriority(os.PRIO_PROCESS, writer.encoder_pid) == min(19, os.getpriority(os.PRIO_PROCESS, 0) + 10)
    assert os.sched_getaffinity(0) == mine  # the calling (drawing) thread is never pinned
    assert (tmp_path / "a.mp4").stat().st_size > 0


def test_pose_thread_runs_on_the_helper_core():
    mine = os.sched_getaffinity(0)
    pose = SimpleNamespace(parts={})

    class Animator:
        def frames(self, stream, only):
            for _ in only:
                yield pose

    seen = []

    class Renderer:
        def prepare(self, parts):  # runs in the pose thread
            seen.append(os.sched_getaffinity(0))
            return "prepared"

    poses = PosesAhead(Animator(), Renderer(), None, np.ones(5, dtype=np.int64))
    try:
        assert list(poses) == [("prepared", 1)] * 5
    finally:
        poses.close()
    assert seen == [helper_core()] * 5
    assert os.sched_getaffinity(0) == mine


def test_cores_are_counted_from_the_affinity_not_the_machine():
    mine = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(mine)})
        assert usable_core_count() == 1
        from fapplayer.dffd.sibson import kernel_threads
        from fapplayer.output.video import x264_threads

        assert x264_threads() == 1 and (os.environ.get("FAPPLAYER_THREADS") or kernel_threads() == 1)
    finally:
        os.sched_setaffinity(0, mine)
    assert usable_core_count() == len(mine)
