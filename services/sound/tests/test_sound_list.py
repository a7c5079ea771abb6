from pathlib import Path

import pytest
from guia_sound.sound_list import SoundListError, load_sound_list, parse_sound_list


def parse(text: str) -> dict:
    return parse_sound_list(text, source="list.xml", base_dir=Path("/maps/m"))


def test_paths_are_relative_to_the_file():
    entries = parse('<sonidos>\n  <sonido id="v1" ruta="sonidos/v1.wav"/>\n</sonidos>')
    assert entries["v1"].path == Path("/maps/m/sonidos/v1.wav")
    assert entries["v1"].line == 2


def test_absolute_path_is_kept():
    assert parse('<sonidos><sonido id="a" ruta="/x/a.ogg"/></sonidos>')["a"].path == Path(
        "/x/a.ogg"
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('<sonidos>\n<sonido id="a" ruta="a.wav">\n</sonidos>', "list.xml:3: malformed XML"),
        ("<mapa>\n</mapa>", "list.xml:1: root element is <mapa>"),
        (
            '<sonidos>\n<sonido ruta="a.wav"/></sonidos>',
            "list.xml:2: <sonido> without attribute 'id'",
        ),
        ('<sonidos><sonido id="a"/></sonidos>', "without attribute 'ruta'"),
        (
            '<sonidos>\n<sonido id="a" ruta="a"/>\n<sonido id="a" ruta="b"/></sonidos>',
            "list.xml:3: duplicate sound id 'a' (first on line 2)",
        ),
        ("<sonidos><grupo/></sonidos>", "unexpected element <grupo>"),
        ("", "malformed XML"),
    ],
)
def test_errors_name_file_and_line(text, message):
    with pytest.raises(SoundListError) as info:
        parse(text)
    assert message in str(info.value)


def test_unreadable_list_file(tmp_path):
    with pytest.raises(SoundListError, match="cannot read the sound list"):
        load_sound_list(tmp_path / "nope.xml")


def test_every_shipped_list_loads_and_every_file_decodes():
    from guia_sound.player import missing_files

    root = Path(__file__).resolve().parents[3] / "maps"
    lists = sorted(root.glob("*/sounds.xml"))
    assert lists, "no maps/*/sounds.xml shipped"
    for path in lists:
        sounds = load_sound_list(path)
        assert "paso_por_favor" in sounds and "bienvenida" in sounds
        assert missing_files(sounds) == [], path
