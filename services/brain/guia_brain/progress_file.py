"""The progress file: written whole or not at all, read back without trusting it.

`write` puts the JSON in a temporary file beside the target, fsyncs it, renames
it over the target and fsyncs the folder, so a crash at any moment leaves the
old file or the new one, never half of one. `read` gives the JSON (None when
there is no file) or why it could not be read; a file that is not JSON is set
aside as `<name>.corrupt` for a person to look at. No transport here.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def resolve(template: str, *, robot_id: str) -> Path | None:
    """The file of `--progress-file` ("{robot_id}" filled in); None when empty (off)."""
    if not template:
        return None
    return Path(template.replace("{robot_id}", robot_id))


def write(path: Path, data: dict[str, Any]) -> None:
    """Replace `path` with `data` atomically (OSError when the disk says no)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    text = json.dumps(data, indent=1, sort_keys=True)
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _sync_dir(path.parent)


def clear(path: Path) -> None:
    """No progress to keep: the file goes (if it is there)."""
    try:
        path.unlink()
    except FileNotFoundError:
        return
    _sync_dir(path.parent)


def _sync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read(path: Path) -> tuple[Any, str]:
    """(the file's JSON, "") ; (None, "") with no file; (None, why) when unreadable."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, ""
    except (OSError, UnicodeDecodeError) as err:
        return None, f"{path}: cannot be read ({err})"
    try:
        return json.loads(text), ""
    except json.JSONDecodeError as err:
        aside = path.with_name(path.name + ".corrupt")
        try:
            os.replace(path, aside)
            kept = f"; kept as {aside}"
        except OSError:
            kept = ""
        return None, f"{path}: corrupt, not JSON ({err}){kept}"
