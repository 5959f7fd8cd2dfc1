"""Which CPU core the helpers of `play` run on: all on one, so the software rasteriser keeps the others.

On a machine without a GPU, Mesa's rasteriser runs one thread per core and splits each frame
among them. The helpers (the thread that poses and shades frames ahead, the writer's thread and
the ffmpeg process) each take a few ms a frame. Left to the scheduler, they land on every core,
delay each rasteriser thread and push its tiles out of cache. Kept on one core, they delay only
that core's rasteriser thread, and the others take over more of the frame. Measured at 640x480 on
a 2-core machine (benchmarks/bench_play.py): play's frame rate against a bare pyrender loop
went from 0.91 to 0.99 (medians of 16 paired rounds). Lowering their priority instead gained
nothing at nice 19. SCHED_IDLE gained about 4 %, but it starves them while other programs keep
the cores busy, and an unprivileged process cannot raise the priority back.

Only the helpers are pinned, never the thread that draws; where affinity is not supported (not
Linux) or the process may use only one core, nothing is done.
"""
from __future__ import annotations

import os


def helper_core() -> set[int] | None:
    """The core for helper threads and processes (the last this process may use), or None for no pinning."""
    try:
        allowed = os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return None
    return {max(allowed)} if len(allowed) > 1 else None


def run_on_helper_core() -> None:
    """Pin the calling thread (or, before exec, a child process) to the helper core; nothing if unsupported."""
    core = helper_core()
    if core is None:
        return
    try:
        os.sched_setaffinity(0, core)  # 0 is the calling thread on Linux, not the whole process
    except OSError:
        pass
