"""The `fapplayer` command: play | batch | sheet | info | fit | compare | say | visemes | export | view | demo.

- parser.py: the argument parser; args.py: what the arguments mean; commands.py: one function
  a sub-command.
Errors a user can fix arrive as `FapplayerError` and are printed as one line (exit 2); nothing
prints a traceback unless FAPPLAYER_DEBUG=1 is set; a stop signal N exits 128 + N.
"""
from __future__ import annotations

import os
import signal
import sys
from collections.abc import Sequence

from ..errors import FapplayerError


_caches_said: list[str] = []  # an unwritable cache is said once a run, whichever cache found it


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A Python warning (the caches, numpy) as one `warning:` line, like the program's own."""
    from ..cache import CacheWarning

    if issubclass(category, CacheWarning):
        if _caches_said:
            return
        _caches_said.append(str(message))
    print(f"warning: {message}", file=sys.stderr)


_stop_said: list[int] = []  # the stop's line is printed once, by the run or by the deadline's watchdog


def _report_stop(signum: int) -> int:
    if not _stop_said:
        _stop_said.append(signum)
        print("error: interrupted" if signum == signal.SIGINT else f"error: stopped by {signal.Signals(signum).name}",
              file=sys.stderr)
    return 128 + signum


#: Seconds from a stop signal to the end of the process, however busy its main thread is (stopping.py).
STOP_DEADLINE = 0.8
#: A batch stops its workers (each ends at once) and writes its report first; the page of
#: `fit --interactive`, which Ctrl-C ends, lets a save under way unwind (its partial files removed).
STOP_DEADLINES = {"batch": 5.0, "fit --interactive": 10.0}


def _stop_deadline(argv: Sequence[str]) -> float:
    from .parser import command_of

    command = command_of(argv)
    if command == "fit" and "--interactive" in argv:
        command = "fit --interactive"
    return STOP_DEADLINES.get(command, STOP_DEADLINE)


def _quiet_stops(info) -> None:
    """A stop that lands in a finaliser or a C library's callback is the stop, not a bug: no traceback."""
    if info.exc_type is not None and issubclass(info.exc_type, KeyboardInterrupt):
        return
    sys.__unraisablehook__(info)


def main(argv: Sequence[str] | None = None, *, program: bool | None = None) -> int:
    """Run the command line; returns the exit code (2 for bad input, 128 + N after signal N).

    `program` (default: when `argv` is None, as the `fapplayer` command runs it) gives a stop its
    deadline: the process ends within STOP_DEADLINE seconds of the signal, whatever it was doing.
    """
    from ..stopping import STOP_SIGNALS, hard_stop

    program = argv is None if program is None else program
    code = _main(argv, program)
    if program and code - 128 in STOP_SIGNALS:
        # Stopped, and said so: end now rather than in the interpreter's shut-down (GL teardown,
        # joins), which nothing bounds; the partial files are already gone.
        hard_stop(code - 128)
    return code


def _main(argv: Sequence[str] | None, program: bool) -> int:
    import warnings

    from ..stopping import Stopped, stopped_by, watch

    from .parser import build_parser, command_of, join_number_lists

    argv = join_number_lists(sys.argv[1:] if argv is None else list(argv))
    if program:
        sys.unraisablehook = _quiet_stops
    deadline = _stop_deadline(argv) if program else None
    _stop_said.clear()
    with watch(deadline=deadline, report=_report_stop):
        try:
            args = build_parser(command_of(argv)).parse_args(argv)
            with warnings.catch_warnings():
                warnings.showwarning = _show_warning
                _caches_said.clear()
                return int(args.func(args) or 0)
        except FapplayerError as exc:
            if stopped_by() is not None:  # the stop broke something half-way (an import): not the input's fault
                return _report_stop(stopped_by())
            print(f"error: {exc.user_message()}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:  # Ctrl-C, or a stop signal (stopping.Stopped)
            return _report_stop(exc.signum if isinstance(exc, Stopped) else signal.SIGINT)
        except BrokenPipeError:
            # `fapplayer info x.fap | head`: the reader left, which is not an error of ours.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except Exception as exc:  # a bug of ours: still one line, the traceback on request
            if stopped_by() is not None:
                return _report_stop(stopped_by())
            if os.environ.get("FAPPLAYER_DEBUG"):
                raise
            print(f"error: internal error: {type(exc).__name__}: {exc} (set FAPPLAYER_DEBUG=1 for the traceback)",
                  file=sys.stderr)
            return 3
