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


# --- where outputs go, checked before any work ---------------------------------------------


@pytest.mark.parametrize(
    "target, message",
    [
        ("/proc/x", "not writable"),
        ("/sys/x", "not writable"),
        ("FILE/sub", "is not a folder"),
        ("FILE/a/b", "is not a folder"),
    ],
)
def test_unwritable_destinations_are_refused_before_work(tmp_path, target, message):
    from pbpf_lab.errors import OutputError
    from pbpf_lab.output import check_output_file, check_output_free

    (tmp_path / "report.json").write_text("{}")
    target = target.replace("FILE", str(tmp_path / "report.json"))
    with pytest.raises(OutputError, match=message):
        check_output_free(target, force=True)
    with pytest.raises(OutputError, match="cannot write"):
        check_output_file(target + ".png")
    assert sorted(os.listdir(tmp_path)) == ["report.json"]  # the probe left nothing


def test_folders_that_must_not_be_replaced(tmp_path, monkeypatch):
    from pbpf_lab.errors import OutputError
    from pbpf_lab.output import check_output_free

    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    for target in (".", str(work), str(tmp_path), "/", ".."):
        with pytest.raises(OutputError, match="refusing to replace"):
            check_output_free(target, force=True)
    (work / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not a folder"):
        check_output_free("notes.txt", force=True)
    assert (work / "notes.txt").read_text() == "mine"


def test_replacing_a_linked_folder_leaves_no_old_sibling(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "out").symlink_to(real)
    with staged_directory(tmp_path / "out", force=True) as d:
        (d / "new.txt").write_text("y")
    assert sorted(os.listdir(tmp_path)) == ["out", "real"]  # no .out.<pid>-<hex>.old
    assert (tmp_path / "out" / "new.txt").exists() and not (tmp_path / "out").is_symlink()


def test_siblings_of_killed_runs_are_removed_by_the_next_write(tmp_path):
    import subprocess
    import sys

    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    stale = tmp_path / f".report.{gone}-0123456789ab.partial"
    stale.mkdir()
    (stale / "half.png").write_bytes(b"x")
    (tmp_path / f".report.{gone}-0123456789ab.tmp").write_bytes(b"x")
    live = tmp_path / f".report.{os.getpid()}-ba9876543210.partial"  # a run still going
    live.mkdir()
    with staged_directory(tmp_path / "report") as d:
        (d / "report.json").write_text("{}")
    assert sorted(os.listdir(tmp_path)) == sorted(["report", live.name])


def test_parent_folders_made_for_a_failed_output_are_removed(tmp_path):
    with pytest.raises(RuntimeError):
        with staged_directory(tmp_path / "a" / "b" / "report"):
            raise RuntimeError("the work failed")
    assert os.listdir(tmp_path) == []


def test_json_is_strict_and_names_always_print():
    import json

    from pbpf_lab.output import json_text, printable

    text = json_text({"clearance_m": float("inf"), "std": [float("nan"), 1.0]})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON")) == {
        "clearance_m": None,
        "std": [None, 1.0],
    }
    odd = b"map\xff\xfe.png".decode("utf-8", "surrogateescape")
    assert printable(odd) == "map\\xff\\xfe.png"  # ASCII: prints in any locale
