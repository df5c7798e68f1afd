"""Provenance stamp for committed tables: commit, package versions, date, command."""
from __future__ import annotations

import datetime as _dt
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["command_line", "commit", "MARKER", "PACKAGES", "previous_command", "ROOT", "stamp", "updated_stamp", "versions",
           "write_below_head"]

PACKAGES = ("numpy", "scipy", "numba", "pandas", "control", "filterpy", "torch", "scikit-learn",
            "hydra-core")
ROOT = Path(__file__).resolve().parent.parent


def commit() -> str:
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout.strip()
        # results/ itself is what is being regenerated: only a change elsewhere makes the
        # tables come from code that is not the commit's
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":(exclude)results"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def versions() -> str:
    out = []
    for p in PACKAGES:
        try:
            out.append(f"{p} {metadata.version(p)}")
        except metadata.PackageNotFoundError:
            pass
    return ", ".join(out)


def command_line(command: str, argv=None) -> str:
    """``command`` followed by its arguments as given (``argv``; None: this process's), the
    line a table's stamp names to regenerate it."""
    return " ".join([command, *(argv if argv is not None else sys.argv[1:])])


def stamp(command: str) -> str:
    """Markdown lines: the regenerating command, commit, date, Python and package versions."""
    from benchmark.protocol import BENCHMARK_VERSION
    from datasets.scenario import SIMULATOR_VERSION

    return (f"Regenerate with `{command}`.\n\n"
            f"Benchmark version {BENCHMARK_VERSION} (simulator {SIMULATOR_VERSION}); commit "
            f"{commit()}, {_dt.date.today().isoformat()}, Python {sys.version.split()[0]}; "
            f"{versions()}.\n")


def previous_command(path) -> str | None:
    """The regenerating command a generated Markdown page at ``path`` names (its stamp's
    "Regenerate with `...`"), or None."""
    try:
        text = Path(path).read_text()
    except OSError:
        return None
    m = re.search(r"Regenerate with `([^`]+)`", text.split(MARKER, 1)[-1])
    return m.group(1) if m else None


def updated_stamp(path, update: str) -> str:
    """`stamp` of a table whose rows of some methods the command ``update`` replaced: the
    regenerating command stays the page's (``path``; ``update`` itself where the page names
    none), and the update is named beside it."""
    return stamp(previous_command(path) or update).replace(
        ".\n\n", f". Updated at this commit by `{update}` (the rows of the methods it names "
        "replaced, every other row read back unchanged).\n\n", 1)


MARKER = "<!-- generated -->"


def write_below_head(path, generated: str, default_head: str) -> None:
    """Write `generated` to the Markdown file `path` below its hand-written head: the text above
    the `<!-- generated -->` line is kept (`default_head` when the file or the line is missing),
    so a table's commentary survives its regeneration."""
    path = Path(path)
    old = path.read_text() if path.exists() else ""
    head = old.split(MARKER)[0] if MARKER in old else default_head
    path.write_text(head + MARKER + "\n" + generated)
