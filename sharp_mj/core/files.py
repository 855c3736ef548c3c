"""Files that survive a killed run and damage that loses nothing.

A file is written to a temporary name beside it and then renamed over it, so a reader sees the old
file or the new one, never half of one. A file found damaged is renamed aside (never deleted or
overwritten), so that whatever it still holds can be looked at.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from sharp_mj.core.exceptions import PathError


def file_sha256(path: Path) -> str:
    """The sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed over it (fsync'd first)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def keep_aside(path: Path) -> Path:
    """Rename a damaged file to ``<name>.damaged`` (``.damaged-2``, ... if taken); returns the
    new path."""
    for k in range(1, 10_000):
        aside = path.with_name(f"{path.name}.damaged" + (f"-{k}" if k > 1 else ""))
        if not aside.exists():
            path.rename(aside)
            return aside
    raise FileExistsError(f"{path}: too many damaged copies kept beside it")


def writable_file(path: Path, what: str) -> Path:
    """``path``, checked before the work whose result it will hold: not a folder, its folder
    created (:class:`~sharp_mj.core.exceptions.PathError` naming it otherwise)."""
    if path.is_dir():
        raise PathError(f"{path}: a folder, where a file belongs ({what})")
    writable_folder(path.parent, f"the folder of the {what}")
    return path


def writable_folder(path: Path, what: str) -> Path:
    """``path``, created if missing (:class:`~sharp_mj.core.exceptions.PathError` naming it where it
    is a file or cannot be created)."""
    if path.exists() and not path.is_dir():
        raise PathError(f"{path}: a file, where a folder belongs ({what})")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PathError(f"{path}: cannot create the {what} ({exc.strerror or exc})") from None
    return path


__all__ = ["atomic_write_text", "file_sha256", "keep_aside", "writable_file", "writable_folder"]
