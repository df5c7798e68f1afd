"""The first thing `python -m benchmark` shows, before the second of imports that precede
anything else: on a terminal, a status line "leakbench: starting ...".

The line has no newline and is erased by the command's first output (to stdout or stderr), so
it never adds a line to what the command prints: a bad value still reads as the one line
`error: KEY=VALUE: why`. Nothing is shown when stderr is not a terminal (a log, a pipe, a test
harness, which read the command's own lines), with `progress=false`, or with Hydra's
information flags.
"""
from __future__ import annotations

import atexit
import re
import sys

__all__ = ["announce"]

CLEAR_LINE = "\r\033[K"  # carriage return, then erase to the end of the line
_OFF = re.compile(r"^progress=(false|no|off|0)$", re.IGNORECASE)
_INFO = ("--help", "-h", "--hydra-help", "--cfg", "-c", "--info", "-i")


class _Status:
    """The pending status line: erased once, by the first write to a wrapped stream or at
    exit; the original streams are put back then."""

    def __init__(self, err, out):
        self.err, self.out = err, out
        self.pending = True
        self.wrappers = ()

    def clear(self) -> None:
        if not self.pending:
            return
        self.pending = False
        sys.stderr, sys.stdout = self.err, self.out
        try:
            self.err.write(CLEAR_LINE)
            self.err.flush()
        except (OSError, ValueError):
            pass


class _ClearFirst:
    """A stream that erases the status line before its first write, and is otherwise the
    stream it wraps."""

    def __init__(self, stream, status: _Status):
        self._stream, self._status = stream, status

    def write(self, text):
        self._status.clear()
        return self._stream.write(text)

    def writelines(self, lines):
        self._status.clear()
        return self._stream.writelines(lines)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def announce(argv=None) -> bool:
    """Show the status line if stderr is a terminal and neither ``progress=false`` nor an
    information flag is in ``argv`` (default: the command line); True if it was shown."""
    argv = list(sys.argv[1:] if argv is None else argv)
    err = sys.stderr
    try:
        terminal = err.isatty()
    except (AttributeError, ValueError):
        terminal = False
    if not terminal or any(_OFF.match(a) or a in _INFO for a in argv):
        return False
    import shutil

    width = shutil.get_terminal_size().columns - 1  # one row: a wrapped line would not erase
    shown = " ".join(argv)
    line = f"leakbench: starting{' ' + shown if shown else ''} ..."
    err.write(line if len(line) <= width else line[:max(0, width - 3)] + "...")
    err.flush()
    status = _Status(err, sys.stdout)
    # the status keeps its wrappers alive: `print` holds its stream without a reference of its
    # own, so a wrapper put out of sys.stdout by its own write must not be freed mid-print
    status.wrappers = (_ClearFirst(err, status), _ClearFirst(sys.stdout, status))
    sys.stderr, sys.stdout = status.wrappers
    atexit.register(status.clear)
    return True
