"""Read a recording back: rows logged per entity (what the tests and the demo check)."""

from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path

from rerun.chunk import RrdReader


def entity_rows(path: str | Path, *, include_static: bool = True) -> Counter[str]:
    """Rows per entity path (without the leading `/`) in the first recording of `path`.

    Raises FileNotFoundError when the file is missing, ValueError when it holds no recording.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {p}")
    rows: Counter[str] = Counter()
    with warnings.catch_warnings():
        # A recording still being written has no footer yet; a whole-file scan is fine here.
        warnings.simplefilter("ignore")
        chunks = RrdReader(p).stream()
        for chunk in chunks:
            if chunk.is_static and not include_static:
                continue
            entity = chunk.entity_path.lstrip("/")
            if entity.startswith("__"):
                continue
            rows[entity] += chunk.num_rows
    return rows
