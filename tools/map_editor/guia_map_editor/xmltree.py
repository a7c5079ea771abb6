"""A small XML tree with line numbers, read with expat, so every error can name its line.

``xml.etree`` forgets where elements were; the seed's files are hand-edited, and the
person fixing one needs "line 44: <obstaculos> opened on line 19 is not closed", not
"mismatched tag".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from xml.parsers import expat


class XmlFileError(ValueError):
    """A file that cannot be loaded, with the file, line and element at fault."""

    def __init__(self, path: str, line: int | None, message: str, element: str | None = None):
        self.path = path
        self.line = line
        self.element = element
        self.reason = message
        where = path if line is None else f"{path}:{line}"
        what = f"<{element}>: " if element else ""
        super().__init__(f"{where}: {what}{message}")


COMMENT = "#comment"


@dataclass
class Element:
    """An element, or a comment (tag ``#comment``, its text in ``text``), with its line."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list[Element] = field(default_factory=list)
    text: str = ""

    def elements(self) -> list[Element]:
        return [c for c in self.children if c.tag != COMMENT]


@dataclass
class Document:
    root: Element
    # System id of the DOCTYPE declaration, if any ("mapa.dtd" in the seed's files).
    doctype_system: str | None = None
    has_internal_subset: bool = False
    # Comments before the root element (a file's header), and after it.
    prolog_comments: list[str] = field(default_factory=list)
    trailing_comment_lines: list[int] = field(default_factory=list)


def parse_document(data: bytes, path: str) -> Document:
    """Parse ``data`` (the bytes of ``path``) into a line-numbered tree, or raise XmlFileError."""
    parser = expat.ParserCreate()
    stack: list[Element] = []
    roots: list[Element] = []
    doc_info: dict[str, object] = {"system": None, "internal": False}
    prolog: list[str] = []
    trailing: list[int] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = Element(tag, dict(attrs), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(element)
        else:
            roots.append(element)
        stack.append(element)

    def end(_tag: str) -> None:
        stack.pop()

    def text(data: str) -> None:
        if stack and stack[-1].tag != COMMENT:
            stack[-1].text += data

    def doctype(_name: str, system_id: str | None, _public_id: str | None, internal: int) -> None:
        doc_info["system"] = system_id
        doc_info["internal"] = bool(internal)

    def comment(data: str) -> None:
        if stack:
            stack[-1].children.append(Element(COMMENT, {}, parser.CurrentLineNumber, text=data))
        elif roots:
            trailing.append(parser.CurrentLineNumber)
        else:
            prolog.append(data)

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text
    parser.StartDoctypeDeclHandler = doctype
    parser.CommentHandler = comment
    try:
        parser.Parse(data, True)
    except expat.ExpatError as err:
        reason = expat.errors.messages[err.code]
        if stack and err.code in (
            expat.errors.codes[expat.errors.XML_ERROR_TAG_MISMATCH],
            expat.errors.codes[expat.errors.XML_ERROR_NO_ELEMENTS],
        ):
            open_element = stack[-1]
            raise XmlFileError(
                path,
                err.lineno,
                f"malformed XML ({reason}): <{open_element.tag}> opened on line "
                f"{open_element.line} is not closed here",
                element=open_element.tag,
            ) from None
        raise XmlFileError(
            path, err.lineno, f"malformed XML ({reason}, column {err.offset + 1})"
        ) from None
    if not roots:
        raise XmlFileError(path, None, "no XML element in the file")
    system = doc_info["system"]
    return Document(
        root=roots[0],
        doctype_system=system if isinstance(system, str) else None,
        has_internal_subset=bool(doc_info["internal"]),
        prolog_comments=prolog,
        trailing_comment_lines=trailing,
    )


def escape_attr(value: str) -> str:
    """Escape an attribute value for double quotes, keeping tabs and newlines exact."""
    return (
        value.replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
        .replace("\t", "&#9;")
        .replace("\n", "&#10;")
        .replace("\r", "&#13;")
    )


def comment_xml(text: str) -> str:
    """A comment as written back: its text exactly, with anything XML forbids defused."""
    while "--" in text:
        text = text.replace("--", "- -")
    if text.endswith("-"):
        text += " "
    return f"<!--{text}-->"


def format_number(value: float) -> str:
    """Integers without a decimal point (the seed writes `x="5150"`), others shortest exact."""
    value = float(value)
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)
