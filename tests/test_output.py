import os

import pytest

from pbpf_lab.errors import OutputExistsError
from pbpf_lab.output import staged_directory, write_json, write_text


def test_write_text_replaces_whole(tmp_path):
    p = tmp_path / "a.txt"
    write_text(p, "one")
    write_text(p, "two")
    assert p.read_text() == "two"
    assert os.listdir(tmp_path) == ["a.txt"]  # no temporary left behind


def test_failed_write_leaves_old_file(tmp_path):
    p = tmp_path / "a.json"
    write_json(p, {"x": 1})
    with pytest.raises(TypeError):
        write_json(p, {"x": object()})  # not serialisable: fails before anything moves
    assert p.read_text().strip() == '{\n  "x": 1\n}'
    assert os.listdir(tmp_path) == ["a.json"]


def test_staged_directory_is_all_or_nothing(tmp_path):
    out = tmp_path / "report"
    with pytest.raises(KeyboardInterrupt):
        with staged_directory(out) as d:
            (d / "half.txt").write_text("x")
            raise KeyboardInterrupt
    assert not out.exists() and os.listdir(tmp_path) == []
    with staged_directory(out) as d:
        (d / "report.json").write_text("{}")
    assert (out / "report.json").exists()
    with pytest.raises(OutputExistsError, match="--force"):
        with staged_directory(out):
            pass
    with staged_directory(out, force=True) as d:
        (d / "new.txt").write_text("y")
    assert sorted(os.listdir(out)) == ["new.txt"]
    assert os.listdir(tmp_path) == ["report"]


def test_outputs_get_the_users_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    try:
        p = write_text(tmp_path / "a.txt", "x")
        with staged_directory(tmp_path / "d") as d:
            (d / "f").write_text("y")
    finally:
        os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
