"""A stop signal is honoured within a second at any point, with no traceback (issue 28, group 4).

The command line's watch gives a stop a deadline (stopping.py): a run whose main thread is
inside a C library's call, or in code that swallowed the stop, is ended by a watchdog thread;
its partial files go first. eSpeak NG's synthesis only records the stop (its callback cannot
raise) and aborts at the next buffer.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from conftest import source_env

#: Far more than the deadline (0.8 s), far less than what the old code took (31-150 s): the test
#: holds the stop to "does not hang", on a loaded machine; the speed is not what it measures.
GENEROUS = 10.0


def run_stopped(code: str, args: list[str], ready: str, *, stdin: str | None = None, after: float = 0.0):
    """Start `python -c code args`, wait for `ready` on its stdout, SIGTERM it; (exit status, stderr, seconds to end)."""
    proc = subprocess.Popen([sys.executable, "-c", code, *args], env=source_env(), stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if stdin is not None:
            proc.stdin.write(stdin)
        proc.stdin.close()
        line = proc.stdout.readline()
        assert ready in line, (line, proc.stderr.read() if proc.poll() is not None else "")
        time.sleep(after)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        seconds = time.monotonic() - t0
        return proc.returncode, proc.stderr.read(), seconds
    finally:
        if proc.poll() is None:
            proc.kill()


#: A command whose main thread swallows every exception and never asks whether it was stopped,
#: as a C library's long call or a careless library would: only the deadline can end it.
STUCK = r"""
import sys, time
import fapplayer.cli.commands as commands
from fapplayer.cli import main
from pathlib import Path
from fapplayer import partials

def stuck(args):
    tmp = partials.claim_partial(Path(args.output))
    print("ready", flush=True)
    while True:
        try:
            time.sleep(0.02)
        except BaseException:
            pass

commands.visemes = stuck
sys.argv = ["fapplayer", "visemes", "x.pho", "-o", sys.argv[1]]
sys.exit(main())
"""


def test_a_run_that_swallows_the_stop_ends_by_the_deadline_and_leaves_nothing(tmp_path):
    code, err, seconds = run_stopped(STUCK, [str(tmp_path / "out.fap")], "ready")
    assert code == 128 + signal.SIGTERM, err
    assert err == "error: stopped by SIGTERM\n"
    assert seconds < GENEROUS
    assert list(tmp_path.iterdir()) == []


#: A stop that lands in a finaliser (as one does while modules import) is printed by Python as
#: "Exception ignored in ...", with a traceback, and is lost there.
IN_A_FINALISER = r"""
import gc, signal, sys, time
import fapplayer.cli.commands as commands
from fapplayer.cli import main
from fapplayer.stopping import raise_if_stopped

class Finalised:
    def __del__(self):
        signal.raise_signal(signal.SIGTERM)

def play(args):
    print("ready", flush=True)
    sys.stdin.read()  # wait for nothing: stdin is closed
    Finalised()
    gc.collect()
    for _ in range(100):
        time.sleep(0.01)
        raise_if_stopped()  # as at each frame of play
    print("not stopped", file=sys.stderr)

commands.play = play
sys.argv = ["fapplayer", "play", "x.fap", "-o", "x.mp4"]
sys.exit(main())
"""


def test_a_stop_in_a_finaliser_prints_no_traceback():
    proc = subprocess.run([sys.executable, "-c", IN_A_FINALISER], env=source_env(), capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert proc.stderr == "error: stopped by SIGTERM\n"


def test_say_stops_within_the_deadline_during_a_long_synthesis(tmp_path):
    from fapplayer import speech

    if not speech.available():
        pytest.skip("eSpeak NG is not installed")
    text = ("The quick brown fox jumps over the lazy dog, and then it runs away into the forest. " * 1300)[:100_000]
    script = ("import sys; from fapplayer.cli import main; print('ready', flush=True); "
              "sys.argv = ['fapplayer'] + sys.argv[1:]; sys.exit(main())")
    code, err, seconds = run_stopped(script, ["say", "-", "-o", str(tmp_path / "big.mp4"), "--wav",
                                              str(tmp_path / "big.wav"), "--quiet"], "ready", stdin=text, after=3.0)
    assert code == 128 + signal.SIGTERM, err
    assert err == "error: stopped by SIGTERM\n", err  # no "Exception ignored on calling ctypes callback"
    assert seconds < GENEROUS
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_stopped_batch_exits_128_plus_the_signal(tmp_path, signum):
    """The README promises 128 + N; a batch said 130 (Ctrl-C's) for every signal (issue 28, group 8)."""
    from test_batch import write_streams

    write_streams(tmp_path / "in", 2, 12000)  # far longer than the wait below: stopped mid-item
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "fapplayer", "batch", str(tmp_path / "in"), "-o", str(out),
                             "--size", "64x48", "--jobs", "1", "--quiet"], env=source_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if out.is_dir() and any(p.suffix == ".mp4" for p in out.iterdir()):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the batch ended before the signal"
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err and [p.name for p in out.iterdir() if ".partial-" in p.name] == []
