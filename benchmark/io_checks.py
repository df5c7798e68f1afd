"""Checks of the paths a job reads and writes, made before any work (and before Hydra writes
its job directory), each a one-line `ConfigError` naming the key and the path.

- `check_output(key, path, overwrite)`: a file the job will write. It must not be a
  directory; its nearest existing ancestor must be a writable directory (a missing parent is
  created when the file is written, by `make_parent`); an existing file is refused unless
  `overwrite` (None: existing files are replaced).
- `check_dir(key, path, must_write)`: a directory the job writes into (a run directory) or
  reads from and writes to (the cache): not a file, and creatable or writable.
- `check_input_file(key, path)`: a file the job reads: it exists and is not a directory.
- `check_text_file(key, path)`: a file read as text (a followed CSV): an input file, readable,
  UTF-8, no NUL.

Writability is tried, not asked (`os.access` says yes to root everywhere, even on a read-only
mount).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from datasets.errors import ConfigError

__all__ = ["check_dir", "check_input_file", "check_output", "check_text_file", "existing_ancestor",
           "is_writable", "make_parent"]

TEXT_PROBE_BYTES = 65536  # how much of a text file is read to tell it from a binary one


def existing_ancestor(path: Path) -> Path:
    """`path` itself if it exists, else its nearest existing ancestor (the working directory
    for a relative path none of whose parts exist)."""
    p = Path(path)
    while not p.exists():
        parent = p.parent
        if parent == p:
            break
        p = parent
    return p if str(p) else Path(".")


def is_writable(directory: Path) -> bool:
    """True when a file can be created in `directory` (tried with a temporary file)."""
    try:
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def _safe_path(key, value) -> Path:
    text = str(value)
    if "\x00" in text:
        raise ConfigError(key, text.replace("\x00", "\\0"), "contains a NUL character")
    return Path(text)


def check_output(key: str, path, overwrite: bool | None = None) -> Path:
    """`path` as a file the job may write (see the module doc); returns it as a Path."""
    out = _safe_path(key, path)
    if out.is_dir():
        raise ConfigError(key, str(out), "is a directory (give a file name)")
    if out.exists() and overwrite is False:
        raise ConfigError(key, str(out), "exists (add overwrite=true to replace it)")
    anc = existing_ancestor(out.parent if str(out.parent) else Path("."))
    if not anc.is_dir():
        raise ConfigError(key, str(out), f"{anc} is not a directory")
    if not is_writable(anc):
        raise ConfigError(key, str(out), f"directory {anc} is not writable")
    return out


def make_parent(path) -> None:
    """Create the missing parent directories of the output file `path`."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)


def check_dir(key: str, path, must_write: bool = True) -> Path:
    """`path` as a directory the job writes into: an existing directory (writable when
    `must_write`), or one that can be created (its nearest existing ancestor a writable
    directory)."""
    d = _safe_path(key, path)
    if d.exists():
        if not d.is_dir():
            raise ConfigError(key, str(d), "is not a directory")
        if must_write and not is_writable(d):
            raise ConfigError(key, str(d), "is not writable")
        return d
    anc = existing_ancestor(d)
    if not anc.is_dir():
        raise ConfigError(key, str(d), f"{anc} is not a directory")
    if not is_writable(anc):
        raise ConfigError(key, str(d), f"cannot be created: directory {anc} is not writable")
    return d


def check_input_file(key: str, path) -> Path:
    """`path` as a file the job reads: no NUL character, not a directory, existing."""
    p = _safe_path(key, path)
    if p.is_dir():
        raise ConfigError(key, str(p), "is a directory (give a file)")
    if not p.is_file():
        raise ConfigError(key, str(p), "no such file")
    return p


def check_text_file(key: str, path) -> Path:
    """`path` as an existing text file (`check_input_file`): readable, UTF-8, without NUL
    bytes (in its first `TEXT_PROBE_BYTES`)."""
    p = check_input_file(key, path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(TEXT_PROBE_BYTES)
    except OSError as e:
        raise ConfigError(key, str(p), f"cannot read: {e.strerror or e}") from None
    line = head.count(b"\n", 0, head.find(b"\x00")) + 1 if b"\x00" in head else None
    if line is not None:
        raise ConfigError(key, str(p), f"line {line}: a NUL byte (a binary file, not CSV text)")
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        if e.start < len(head) - 4:  # not just a multi-byte character cut by the probe
            line = head.count(b"\n", 0, e.start) + 1
            raise ConfigError(key, str(p), f"line {line}: not UTF-8 text (a binary file?)") from None
    return p

