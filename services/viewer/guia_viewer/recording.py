"""Read a recording back: rows logged per entity (what the tests and the demo check)."""

from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path
from typing import Any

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


def component_rows(
    path: str | Path, entity: str, component: str = "Points2D:positions"
) -> list[list[Any]]:
    """The values of one component (`Archetype:field`) of `entity`, one list per row logged,
    in file order (positions as `[x, y]`).

    Raises FileNotFoundError when the file is missing.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {p}")
    out: list[list[Any]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for chunk in RrdReader(p).stream():
            if chunk.entity_path.lstrip("/") != entity:
                continue
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                out.extend(row or [] for row in batch.column(component).to_pylist())
    return out
