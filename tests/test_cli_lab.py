"""`pbpf-lab lab` and `pbpf-lab app`: a Jupyter server for a student, on 127.0.0.1 only."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from pbpf_lab.cli import main
from pbpf_lab.cli._jupyter import copy_notebooks, pick_port
from pbpf_lab.errors import ServerError, SettingsError

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))


def test_the_notebooks_are_copied_and_an_edited_copy_is_kept(tmp_path):
    folder, copied, kept = copy_notebooks(tmp_path / "work")
    assert copied == SHIPPED and kept == []
    walk = folder / "01_walkthrough.ipynb"
    assert walk.read_bytes() == (ROOT / "notebooks" / "01_walkthrough.ipynb").read_bytes()
    walk.write_text("my edits")
    (folder / "app.ipynb").unlink()
    _, copied, kept = copy_notebooks(folder)
    assert copied == ["app.ipynb"] and kept == ["01_walkthrough.ipynb"]
    assert walk.read_text() == "my edits"  # never overwritten
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no leftovers


def test_a_taken_port_is_refused_in_one_line(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(ServerError, match=f"port {port}"):
            pick_port(port)
        for command in ("lab", "app"):
            assert main([command, "--no-browser", "--port", str(port)]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and f"port {port} on 127.0.0.1 is taken" in err
    assert list(tmp_path.iterdir()) == []  # refused before copying anything
    with pytest.raises(SettingsError):
        pick_port(70000)
    assert 1024 <= pick_port(None) <= 65535


def test_an_unknown_notebook_is_refused(tmp_path, capsys):
    assert main(["lab", "nosuch", "--no-browser", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no notebook 'nosuch.ipynb'" in err and "01_walkthrough" in err


def _serve(args, cwd, timeout=90):
    exe = Path(sys.executable).with_name("pbpf-lab")
    proc = subprocess.Popen(
        [str(exe), *args, "--no-browser"],
        cwd=cwd,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + timeout
    for line in proc.stdout:
        m = re.search(r"http://127\.0\.0\.1:(\d+)(/\S*)\?token=(\w+)", line)
        if m or time.monotonic() > deadline:
            break
    assert m, proc.stderr.read()
    return proc, int(m.group(1)), m.group(2), m.group(3)


class _NoRedirect(urllib.request.HTTPRedirectHandler):
    def redirect_request(self, *args, **kwargs):
        return None  # a redirect to the login page is an answer, not to be followed


def _get(url):
    try:
        with urllib.request.build_opener(_NoRedirect).open(url, timeout=60) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, ""


def _listeners(port):
    out = subprocess.run(["ss", "-Hltn", f"sport = :{port}"], capture_output=True, text=True)
    return [line.split()[3] for line in out.stdout.splitlines()]


def _stop(proc, port):
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "stopped" in out
    for _ in range(50):  # the server is gone with the command
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) != 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"something still listens on {port}")


@pytest.mark.skipif(
    not Path(sys.executable).with_name("pbpf-lab").exists(), reason="needs the installed command"
)
def test_lab_serves_the_walkthrough_on_loopback_behind_a_token(tmp_path):
    proc, port, path, token = _serve(["lab", "--dir", "work"], tmp_path)
    try:
        assert path == "/lab/tree/01_walkthrough.ipynb"
        assert sorted(p.name for p in (tmp_path / "work").glob("*.ipynb")) == SHIPPED
        base = f"http://127.0.0.1:{port}"
        status, body = _get(f"{base}/api/contents/01_walkthrough.ipynb?token={token}")
        assert status == 200 and "walk-through" in body
        assert _get(f"{base}/api/contents/01_walkthrough.ipynb")[0] == 403  # no token
        if subprocess.run(["which", "ss"], capture_output=True).returncode == 0:
            assert _listeners(port) == [f"127.0.0.1:{port}"]
    finally:
        _stop(proc, port)


@pytest.mark.skipif(
    not Path(sys.executable).with_name("pbpf-lab").exists(), reason="needs the installed command"
)
def test_app_serves_the_lab_without_code_cells(tmp_path):
    proc, port, path, token = _serve(["app"], tmp_path)
    try:
        base = f"http://127.0.0.1:{port}"
        status, body = _get(f"{base}/?token={token}")
        # Voila ran the notebook: the page holds the LabApp's widget view, not its code.
        assert status == 200 and "application/vnd.jupyter.widget-view+json" in body
        assert "LabApp(" not in body
        assert _get(f"{base}/")[0] in (302, 403)  # to the login page: no token
    finally:
        _stop(proc, port)
