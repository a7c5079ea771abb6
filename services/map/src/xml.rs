//! A small element tree read with quick-xml, keeping the line of every
//! element so errors name file, line and element. Only what the seed's map
//! and tour files use: elements and attributes (text, comments, the DOCTYPE
//! and the XML declaration are skipped). Files are decoded first by
//! [`decode`]: the encoding their byte order mark or XML declaration names.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// A problem in an input file, named by file, line and element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: <{element}>: {message}")]
pub struct FileError {
    pub file: String,
    pub line: usize,
    pub element: String,
    pub message: String,
}

/// A non-fatal remark about an input file (unknown element or attribute).
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    pub file: String,
    pub line: usize,
    pub element: String,
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}:{}: <{}>: {}",
            self.file, self.line, self.element, self.message
        )
    }
}

/// One element: its name, line (1-based), attributes in file order, children.
#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub line: usize,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
}

struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Lines { starts }
    }
    fn line_of(&self, offset: usize) -> usize {
        match self.starts.binary_search(&offset) {
            Ok(i) => i + 1,
            Err(i) => i,
        }
    }
}

/// Decodes the bytes of an XML file as XML 1.0 (appendix F) says: by its
/// byte order mark (UTF-8, UTF-16 LE or BE), else by the first bytes of a
/// UTF-16 declaration without one, else by the `encoding` its declaration
/// names (UTF-8 when none: what a 2006 Java editor on a Spanish desktop
/// writes is `ISO-8859-1`). ISO-8859-1 is each byte as its code point (as
/// expat reads it); any other label is decoded with `encoding_rs`. Bytes
/// that are not of the encoding, an unknown label, or a UTF-16 label on a
/// file that is not, are an error naming the file, the line and the
/// encoding.
pub fn decode(bytes: &[u8], file: &str) -> Result<String, FileError> {
    let fail = |line: usize, message: String| FileError {
        file: file.to_string(),
        line,
        element: "xml".into(),
        message,
    };
    let utf16 = |body: &[u8], enc: &'static encoding_rs::Encoding| {
        enc.decode_without_bom_handling_and_without_replacement(body)
            .map(|t| t.into_owned())
            .ok_or_else(|| {
                fail(
                    0,
                    format!("not valid {} (an odd or unpaired code unit)", enc.name()),
                )
            })
    };
    match bytes {
        [0xEF, 0xBB, 0xBF, rest @ ..] => {
            return utf8(rest, file, "UTF-8 (it starts with a UTF-8 byte order mark)")
        }
        [0xFF, 0xFE, rest @ ..] => return utf16(rest, encoding_rs::UTF_16LE),
        [0xFE, 0xFF, rest @ ..] => return utf16(rest, encoding_rs::UTF_16BE),
        [0x3C, 0x00, 0x3F, 0x00, ..] => return utf16(bytes, encoding_rs::UTF_16LE),
        [0x00, 0x3C, 0x00, 0x3F, ..] => return utf16(bytes, encoding_rs::UTF_16BE),
        _ => {}
    }
    let label = declared_encoding(bytes);
    let Some(label) = label else {
        return utf8(bytes, file, "UTF-8 (its XML declaration names no encoding)");
    };
    let lower = label.to_ascii_lowercase();
    match lower.as_str() {
        "utf-8" | "utf8" => utf8(bytes, file, "UTF-8, as its XML declaration says"),
        "iso-8859-1" | "iso_8859-1" | "iso8859-1" | "latin1" | "latin-1" | "l1" | "cp819" | "iso-ir-100" => {
            Ok(bytes.iter().map(|&b| char::from(b)).collect())
        }
        "us-ascii" | "ascii" => match bytes.iter().position(|&b| b >= 0x80) {
            Some(at) => Err(fail(
                line_at(bytes, at),
                format!("byte 0x{:02X} is not US-ASCII, which its XML declaration names", bytes[at]),
            )),
            None => Ok(bytes.iter().map(|&b| char::from(b)).collect()),
        },
        _ if lower.starts_with("utf-16") || lower.starts_with("ucs-2") => Err(fail(
            1,
            format!("its XML declaration names {label}, but the file has neither a UTF-16 byte order mark nor UTF-16 bytes"),
        )),
        _ => {
            let enc = encoding_rs::Encoding::for_label(label.as_bytes()).ok_or_else(|| {
                fail(1, format!("unknown encoding \"{label}\" in the XML declaration (UTF-8, UTF-16, ISO-8859-1, windows-1252 and the other WHATWG labels are read)"))
            })?;
            enc.decode_without_bom_handling_and_without_replacement(bytes)
                .map(|t| t.into_owned())
                .ok_or_else(|| fail(0, format!("bytes that are not {label}, which its XML declaration names")))
        }
    }
}

/// The line (1-based) of byte `at`.
fn line_at(bytes: &[u8], at: usize) -> usize {
    bytes[..at.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Strict UTF-8, or an error naming the line and the first bad byte.
fn utf8(bytes: &[u8], file: &str, why: &str) -> Result<String, FileError> {
    String::from_utf8(bytes.to_vec()).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        FileError {
            file: file.to_string(),
            line: line_at(bytes, at),
            element: "xml".into(),
            message: format!(
                "byte 0x{:02X} is not valid {why}; name the file's encoding in its declaration, e.g. <?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>",
                bytes[at]
            ),
        }
    })
}

/// The `encoding` pseudo-attribute of an ASCII-compatible XML declaration.
fn declared_encoding(bytes: &[u8]) -> Option<String> {
    let head = bytes.strip_prefix(b"<?xml")?;
    let end = head.windows(2).take(1024).position(|w| w == b"?>")?;
    let decl = std::str::from_utf8(&head[..end]).ok()?;
    let at = decl.find("encoding")?;
    let rest = decl[at + "encoding".len()..]
        .trim_start()
        .strip_prefix('=')?
        .trim_start();
    let quote = rest.chars().next().filter(|c| *c == '"' || *c == '\'')?;
    let value = &rest[1..];
    let close = value.find(quote)?;
    Some(value[..close].to_string())
}

/// Parses `text` (from `file`) into its root element.
pub fn parse(text: &str, file: &str) -> Result<Element, FileError> {
    let lines = Lines::new(text);
    let mut reader = Reader::from_str(text);
    // We check end names ourselves to say which element was left open and where.
    reader.config_mut().check_end_names = false;
    let err = |line: usize, element: &str, message: String| FileError {
        file: file.to_string(),
        line,
        element: element.to_string(),
        message,
    };
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let before = reader.buffer_position() as usize;
        let event = reader.read_event().map_err(|e| {
            let at = reader.error_position() as usize;
            let open = stack.last().map_or("document", |e| e.name.as_str());
            err(lines.line_of(at), open, format!("malformed XML: {e}"))
        })?;
        let after = reader.buffer_position() as usize;
        let tag_at = text[before..after.min(text.len())]
            .find('<')
            .map_or(before, |i| before + i);
        let line = lines.line_of(tag_at);
        match event {
            Event::Start(ref start) | Event::Empty(ref start) => {
                let is_empty = matches!(event, Event::Empty(_));
                let element = element_of(start, line, file)?;
                if root.is_some() && stack.is_empty() {
                    return Err(err(line, &element.name, "a second root element".into()));
                }
                if is_empty {
                    attach(&mut stack, &mut root, element);
                } else {
                    stack.push(element);
                }
            }
            Event::End(end) => {
                let name = String::from_utf8_lossy(end.name().as_ref()).into_owned();
                let Some(open) = stack.pop() else {
                    return Err(err(line, &name, format!("</{name}> closes nothing")));
                };
                if open.name != name {
                    return Err(err(
                        line,
                        &name,
                        format!(
                            "malformed XML: </{name}> found while <{}> (opened at line {}) is \
                             still open; a closing </{}> is missing",
                            open.name, open.line, open.name
                        ),
                    ));
                }
                attach(&mut stack, &mut root, open);
            }
            Event::Eof => break,
            Event::Text(t) => {
                let content = String::from_utf8_lossy(t.as_ref()).trim().to_string();
                if !content.is_empty() && stack.is_empty() {
                    return Err(err(
                        line,
                        "document",
                        format!("text outside the root: {content:?}"),
                    ));
                }
            }
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err(err(
            open.line,
            &open.name,
            format!(
                "malformed XML: <{}> is never closed (file ends first)",
                open.name
            ),
        ));
    }
    root.ok_or_else(|| err(1, "document", "no root element".into()))
}

fn attach(stack: &mut [Element], root: &mut Option<Element>, element: Element) {
    match stack.last_mut() {
        Some(parent) => parent.children.push(element),
        None => *root = Some(element),
    }
}

fn element_of(start: &BytesStart<'_>, line: usize, file: &str) -> Result<Element, FileError> {
    let name = String::from_utf8_lossy(start.name().as_ref()).into_owned();
    let mut attrs = Vec::new();
    for attr in start.attributes() {
        let attr = attr.map_err(|e| FileError {
            file: file.to_string(),
            line,
            element: name.clone(),
            message: format!("malformed attribute: {e}"),
        })?;
        let key = String::from_utf8_lossy(attr.key.as_ref()).into_owned();
        let value = attr
            .unescape_value()
            .map(|v| v.into_owned())
            .unwrap_or_else(|_| String::from_utf8_lossy(&attr.value).into_owned());
        attrs.push((key, value));
    }
    Ok(Element {
        name,
        line,
        attrs,
        children: Vec::new(),
    })
}

impl Element {
    /// The attribute's value, if present.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn error(&self, file: &str, message: String) -> FileError {
        FileError {
            file: file.to_string(),
            line: self.line,
            element: self.name.clone(),
            message,
        }
    }

    /// A required number attribute.
    pub fn number(&self, key: &str, file: &str) -> Result<f64, FileError> {
        let raw = self
            .attr(key)
            .ok_or_else(|| self.error(file, format!("missing attribute `{key}`")))?;
        parse_number(raw)
            .ok_or_else(|| self.error(file, format!("attribute `{key}`=\"{raw}\" is not a number")))
    }

    /// An optional number attribute with its default.
    pub fn number_or(&self, key: &str, default: f64, file: &str) -> Result<f64, FileError> {
        match self.attr(key) {
            None => Ok(default),
            Some(_) => self.number(key, file),
        }
    }

    /// An optional yes/no attribute with its default: `true`/`false`, `1`/`0`,
    /// `si`/`no` (any case, `sí` too); anything else is an error, never false.
    pub fn flag_or(&self, key: &str, default: bool, file: &str) -> Result<bool, FileError> {
        let Some(raw) = self.attr(key) else {
            return Ok(default);
        };
        parse_flag(raw).ok_or_else(|| {
            self.error(
                file,
                format!("attribute `{key}`=\"{raw}\" is not true/false (1/0, si/no)"),
            )
        })
    }

    /// An error about this element.
    pub fn fail(&self, file: &str, message: impl Into<String>) -> FileError {
        self.error(file, message.into())
    }

    /// Warnings for attributes not in `known`.
    pub fn unknown_attrs(&self, known: &[&str], file: &str, out: &mut Vec<Warning>) {
        for (k, _) in &self.attrs {
            if !known.contains(&k.as_str()) {
                out.push(Warning {
                    file: file.to_string(),
                    line: self.line,
                    element: self.name.clone(),
                    message: format!("unknown attribute `{k}` ignored"),
                });
            }
        }
    }

    /// A warning for this element being unknown where it stands.
    pub fn unknown(&self, parent: &str, file: &str) -> Warning {
        Warning {
            file: file.to_string(),
            line: self.line,
            element: self.name.clone(),
            message: format!("unknown element inside <{parent}> ignored"),
        }
    }
}

fn parse_number(raw: &str) -> Option<f64> {
    raw.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

fn parse_flag(raw: &str) -> Option<bool> {
    match raw.trim().to_lowercase().as_str() {
        "true" | "1" | "si" | "sí" => Some(true),
        "false" | "0" | "no" => Some(false),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "<?xml version=\"1.0\" encoding=\"ENC\"?>\n<mapa id=\"Año_ñandú\"/>\n";

    fn doc(enc: &str) -> String {
        DOC.replace("ENC", enc)
    }

    fn root_id(text: &str) -> String {
        parse(text, "m.xml")
            .unwrap()
            .attr("id")
            .unwrap()
            .to_string()
    }

    #[test]
    fn latin1_utf16_and_windows_1252_files_read_as_their_declaration_says() {
        let latin1: Vec<u8> = doc("ISO-8859-1").chars().map(|c| c as u32 as u8).collect();
        assert_eq!(root_id(&decode(&latin1, "m.xml").unwrap()), "Año_ñandú");
        let utf16le = |t: &str| {
            t.encode_utf16()
                .flat_map(u16::to_le_bytes)
                .collect::<Vec<u8>>()
        };
        let utf16be = |t: &str| {
            t.encode_utf16()
                .flat_map(u16::to_be_bytes)
                .collect::<Vec<u8>>()
        };
        let text = doc("UTF-16");
        for bytes in [
            [vec![0xFF, 0xFE], utf16le(&text)].concat(),
            [vec![0xFE, 0xFF], utf16be(&text)].concat(),
            utf16le(&text),
            utf16be(&text),
        ] {
            assert_eq!(root_id(&decode(&bytes, "m.xml").unwrap()), "Año_ñandú");
        }
        let bom8 = [vec![0xEF, 0xBB, 0xBF], doc("UTF-8").into_bytes()].concat();
        assert_eq!(root_id(&decode(&bom8, "m.xml").unwrap()), "Año_ñandú");
        let mut cp1252: Vec<u8> = doc("windows-1252")
            .chars()
            .map(|c| c as u32 as u8)
            .collect();
        let at = cp1252.iter().position(|&b| b == b'_').unwrap();
        cp1252.insert(at, 0x80);
        assert_eq!(root_id(&decode(&cp1252, "m.xml").unwrap()), "Año€_ñandú");
        let undeclared = "<mapa id=\"Año\"/>";
        assert_eq!(
            root_id(&decode(undeclared.as_bytes(), "m.xml").unwrap()),
            "Año"
        );
    }

    #[test]
    fn bytes_not_of_the_encoding_are_an_error_naming_file_line_and_encoding() {
        // Latin-1 bytes in a file that declares UTF-8 (or nothing).
        let latin1: Vec<u8> = doc("UTF-8").chars().map(|c| c as u32 as u8).collect();
        let e = decode(&latin1, "m.xml").unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("m.xml", 2));
        assert!(
            e.message.contains("0xF1") && e.message.contains("ISO-8859-1"),
            "{e}"
        );
        let e = decode(
            &latin1[latin1.iter().position(|&b| b == b'\n').unwrap() + 1..],
            "m.xml",
        )
        .unwrap_err();
        assert!(e.message.contains("names no encoding"), "{e}");
        let ascii: Vec<u8> = doc("US-ASCII").chars().map(|c| c as u32 as u8).collect();
        assert!(decode(&ascii, "m.xml")
            .unwrap_err()
            .message
            .contains("US-ASCII"));
        let e = decode(doc("klingon").as_bytes(), "m.xml").unwrap_err();
        assert!(e.message.contains("unknown encoding \"klingon\""), "{e}");
        let e = decode(doc("UTF-16").as_bytes(), "m.xml").unwrap_err();
        assert!(
            e.message.contains("neither a UTF-16 byte order mark"),
            "{e}"
        );
        let odd = [0xFF, 0xFE, b'<', 0x00, 0x00, 0xD8];
        assert!(decode(&odd, "m.xml")
            .unwrap_err()
            .message
            .contains("UTF-16LE"));
    }

    #[test]
    fn lines_and_nesting() {
        let text = "<?xml version=\"1.0\"?>\n<a x=\"1\">\n  <b/>\n  <c>\n  </c>\n</a>\n";
        let root = parse(text, "t.xml").unwrap();
        assert_eq!(root.name, "a");
        assert_eq!(root.line, 2);
        assert_eq!(root.children.len(), 2);
        assert_eq!(root.children[1].line, 4);
    }

    #[test]
    fn missing_close_names_the_open_element() {
        let text = "<a>\n<b>\n<c/>\n</a>\n";
        let e = parse(text, "t.xml").unwrap_err();
        assert_eq!(e.line, 4);
        assert!(e.message.contains("<b> (opened at line 2)"), "{e}");
    }

    #[test]
    fn unclosed_at_eof() {
        let e = parse("<a>\n<b>\n", "t.xml").unwrap_err();
        assert!(e.message.contains("never closed"), "{e}");
    }

    #[test]
    fn non_numeric_attribute() {
        let root = parse("<a x=\"abc\"/>", "t.xml").unwrap();
        let e = root.number("x", "t.xml").unwrap_err();
        assert!(e.to_string().contains("`x`=\"abc\" is not a number"));
        assert!(root
            .number("y", "t.xml")
            .unwrap_err()
            .message
            .contains("missing"));
    }

    #[test]
    fn flags_in_any_case_and_nothing_else() {
        let root = parse(
            "<a t=\"TRUE\" s=\"Si\" u=\"1\" f=\"False\" n=\" no \" z=\"0\" bad=\"yes\"/>",
            "t.xml",
        )
        .unwrap();
        for key in ["t", "s", "u"] {
            assert!(root.flag_or(key, false, "t.xml").unwrap(), "{key}");
        }
        for key in ["f", "n", "z"] {
            assert!(!root.flag_or(key, true, "t.xml").unwrap(), "{key}");
        }
        assert!(root.flag_or("absent", true, "t.xml").unwrap());
        let e = root.flag_or("bad", false, "t.xml").unwrap_err();
        assert_eq!((e.line, e.element.as_str()), (1, "a"));
        assert!(e.message.contains("`bad`=\"yes\" is not true/false"), "{e}");
    }
}
