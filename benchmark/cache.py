"""`python -m benchmark.cache info|clear`: where the cache is, how big, and emptying it.

    python -m benchmark.cache info                 location, size and files, by kind
    python -m benchmark.cache clear --yes          remove the cached trials and fitted detectors
    python -m benchmark.cache info --dir PATH      another cache (default: $LEAKBENCH_CACHE,
                                                   else ~/.cache/leakbench; a job's cache_dir=)

The cache holds simulated trial chunks (`trials/`, one `.npz` per chunk of up to 64 trials:
float32 measurements and int8 labels, about 17 bytes per sample, so 0.68 MB per default 40 s
trial) and fitted detectors (`detectors/`, small). Everything in it is recomputed on demand, so
clearing it costs only time. `clear` removes only those two directories (and the temporary
files of interrupted writes in them), never anything else a mistyped path may hold, and asks
for `--yes`; without it, it says what it would remove and exits with status 2.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from datasets.cache import default_dir

__all__ = ["KINDS", "clear", "main", "summary"]

KINDS = ("trials", "detectors")  # the cache's own subdirectories


def _human(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n} B"


def summary(root: Path) -> dict:
    """{kind: (files, bytes)} of the cache at `root` (kinds of `KINDS`; absent ones are 0)."""
    out = {}
    for kind in KINDS:
        files = [p for p in (root / kind).rglob("*") if p.is_file()] if (root / kind).is_dir() else []
        out[kind] = (len(files), sum(p.stat().st_size for p in files))
    return out


def clear(root: Path) -> tuple[int, int]:
    """Remove the cache's own subdirectories; (files, bytes) removed."""
    parts = summary(root)
    for kind in KINDS:
        shutil.rmtree(root / kind, ignore_errors=True)
    return sum(f for f, _ in parts.values()), sum(b for _, b in parts.values())


def _report(root: Path) -> str:
    parts = summary(root)
    files = sum(f for f, _ in parts.values())
    size = sum(b for _, b in parts.values())
    lines = [f"cache: {root}" + ("" if root.is_dir() else " (does not exist yet)"),
             f"  total      {_human(size):>9s}  {files} files"]
    for kind, (f, b) in parts.items():
        lines.append(f"  {kind + '/':10s} {_human(b):>9s}  {f} files")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmark.cache",
                                     description="Show or clear leakbench's cache of simulated "
                                                 "trials and fitted detectors.")
    parser.add_argument("command", choices=("info", "clear"))
    parser.add_argument("--dir", default=None,
                        help="the cache directory (default: $LEAKBENCH_CACHE or ~/.cache/leakbench)")
    parser.add_argument("--yes", action="store_true", help="clear: really remove the files")
    args = parser.parse_args(argv)
    root = Path(args.dir) if args.dir else default_dir()
    if root.exists() and not root.is_dir():
        print(f"error: --dir={root}: is not a directory", file=sys.stderr)
        return 2
    if args.command == "info":
        print(_report(root))
        return 0
    parts = summary(root)
    files, size = sum(f for f, _ in parts.values()), sum(b for _, b in parts.values())
    if not args.yes:
        print(f"error: clear: would remove {files} files ({_human(size)}) from {root}; "
              f"add --yes to remove them", file=sys.stderr)
        return 2
    files, size = clear(root)
    print(f"removed {files} files ({_human(size)}) from {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
