"""The progress file: written whole (no temporary left), read back, a corrupt one set aside."""

from guia_brain import progress_file


def test_write_read_clear(tmp_path):
    path = progress_file.resolve(str(tmp_path / "s" / "brain-{robot_id}.json"), robot_id="r1")
    assert path == tmp_path / "s" / "brain-r1.json"
    assert progress_file.read(path) == (None, "")  # no file: nothing, no error
    progress_file.write(path, {"goal_index": 1})
    progress_file.write(path, {"goal_index": 2})
    assert progress_file.read(path) == ({"goal_index": 2}, "")
    assert [p.name for p in path.parent.iterdir()] == ["brain-r1.json"]  # no temporary left
    progress_file.clear(path)
    progress_file.clear(path)  # twice: no error
    assert not path.exists()
    assert progress_file.resolve("", robot_id="r1") is None  # off


def test_a_file_that_is_not_json_is_set_aside(tmp_path):
    path = tmp_path / "p.json"
    path.write_text('{"goal_index": 1, "goa')
    data, why = progress_file.read(path)
    assert data is None and "corrupt, not JSON" in why and "kept as" in why
    assert not path.exists() and (tmp_path / "p.json.corrupt").exists()
