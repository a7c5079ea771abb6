"""Saving that never loses work: a temp file beside the target, fsync, then rename.

A file is identified by the SHA-256 of its bytes when it was loaded; saving over a file
whose bytes changed since (another editor, a ``git pull``) is refused unless the caller
says the person confirmed it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import stat
import tempfile
from pathlib import Path


class ConflictError(Exception):
    """The file on disk is not the one the editor loaded."""


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def current_digest(path: Path) -> str | None:
    """The digest of the file's bytes now, or None if there is no file."""
    try:
        return digest(path.read_bytes())
    except FileNotFoundError:
        return None


def check_unchanged(path: Path, base_digest: str | None) -> None:
    """Raise ConflictError if ``path`` is not what was loaded (``None``: it did not exist)."""
    now = current_digest(path)
    if now == base_digest:
        return
    if base_digest is None:
        raise ConflictError(f"{path} already exists and was not loaded in this editor")
    if now is None:
        raise ConflictError(f"{path} was deleted since it was loaded")
    raise ConflictError(f"{path} was changed on disk since it was loaded")


def atomic_write(path: Path, data: bytes) -> str:
    """Write ``data`` to ``path`` through a temp file and a rename; returns the new digest.

    The old file stays whole until the rename; its permission bits are kept. A crash
    at any point leaves either the old file or the new one, never half of either.
    """
    path = path.resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = None
    with contextlib.suppress(FileNotFoundError):
        mode = stat.S_IMODE(path.stat().st_mode)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode if mode is not None else 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    # The rename itself is durable once the directory entry is on disk.
    with contextlib.suppress(OSError):
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    return digest(data)
