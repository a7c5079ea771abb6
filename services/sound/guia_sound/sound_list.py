"""The sound list file (the seed's `sonidos.xml`): sound ids to files.

```xml
<sonidos>
  <sonido id="vitrina1" ruta="sonidos/vitrina1.wav"/>
</sonidos>
```

Paths are relative to the list file. Errors name the file, the line and
what is wrong; a list with any error is rejected whole (never half-loaded).
"""

from __future__ import annotations

import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path


class SoundListError(ValueError):
    """The sound list file cannot be used; the message names file and line."""


@dataclass(frozen=True)
class SoundEntry:
    sound_id: str
    path: Path
    line: int


def parse_sound_list(text: str, *, source: str, base_dir: Path) -> dict[str, SoundEntry]:
    """Parse a sound list from `text`; `source` names it in errors.

    >>> text = '<sonidos><sonido id="a" ruta="s/a.wav"/></sonidos>'
    >>> entries = parse_sound_list(text, source="x.xml", base_dir=Path("/m"))
    >>> str(entries["a"].path)
    '/m/s/a.wav'
    """
    entries: dict[str, SoundEntry] = {}
    depth = 0
    root_seen = False
    parser = xml.parsers.expat.ParserCreate()

    def fail(message: str) -> None:
        raise SoundListError(f"{source}:{parser.CurrentLineNumber}: {message}")

    def start(name: str, attrs: dict[str, str]) -> None:
        nonlocal depth, root_seen
        depth += 1
        if depth == 1:
            if name != "sonidos":
                fail(f"root element is <{name}>, expected <sonidos>")
            root_seen = True
            return
        if depth > 2 or name != "sonido":
            fail(f"unexpected element <{name}> (only <sonido> inside <sonidos>)")
        sound_id = attrs.get("id", "").strip()
        route = attrs.get("ruta", "").strip()
        if not sound_id:
            fail("<sonido> without attribute 'id'")
        if not route:
            fail(f"<sonido id=\"{sound_id}\"> without attribute 'ruta'")
        if sound_id in entries:
            first = entries[sound_id].line
            fail(f"duplicate sound id '{sound_id}' (first on line {first})")
        path = Path(route) if Path(route).is_absolute() else base_dir / route
        entries[sound_id] = SoundEntry(sound_id, path, parser.CurrentLineNumber)

    def end(_name: str) -> None:
        nonlocal depth
        depth -= 1

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        raise SoundListError(
            f"{source}:{exc.lineno}: malformed XML: {xml.parsers.expat.ErrorString(exc.code)}"
        ) from None
    if not root_seen:
        raise SoundListError(f"{source}: empty file, expected <sonidos>")
    return entries


def load_sound_list(path: Path) -> dict[str, SoundEntry]:
    """Read and parse the sound list at `path` (paths inside relative to it)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SoundListError(f"{path}: cannot read the sound list: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise SoundListError(f"{path}: not UTF-8 text ({exc.reason})") from None
    return parse_sound_list(text, source=str(path), base_dir=path.parent)
