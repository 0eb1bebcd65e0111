"""A real JupyterHub on 127.0.0.1 for a test: started, driven through its REST API, stopped.

The Hub is ``jupyterhub`` from PyPI with ``configurable-http-proxy`` from npm (``.ci/run``
installs it into ``node_modules/``), the shared-password authenticator and the simple local
spawner: every user's server is a process of this unix user, with a home of its own under the
Hub's folder. A service token with the roles a test needs (users, servers, tokens, access to
the servers) drives it. Every port is a free one on 127.0.0.1. :meth:`Hub.stop` sends SIGINT,
which makes the Hub stop its proxy and every server it spawned, and then checks that no
process of the Hub's tree is left; every request loop is bounded by a deadline.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from browser._lab_driver import descendants  # noqa: E402, F401 - also the round trip's

HOST = "127.0.0.1"
SERVICE = "roundtrip"
#: What the service token may do: make users, start and stop their servers, make tokens, and
#: reach the servers' own APIs (contents, kernels, nbgrader's assignment list) as them.
SCOPES = ["admin:users", "admin:servers", "tokens", "access:servers", "read:users"]


def proxy_command() -> str | None:
    """``configurable-http-proxy`` from the repository's ``node_modules`` or from PATH."""
    local = ROOT / "node_modules" / ".bin" / "configurable-http-proxy"
    return str(local) if local.exists() else shutil.which("configurable-http-proxy")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((HOST, port)) == 0


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


@dataclass
class HubError(RuntimeError):
    """A Hub request that failed: its method, path, status and body."""

    method: str
    path: str
    status: int
    body: str

    def __str__(self) -> str:
        return f"{self.method} {self.path}: HTTP {self.status}: {self.body[:500]}"


@dataclass
class Hub:
    """A JupyterHub in ``root`` (its config, database, logs and the users' homes).

    Parameters
    ----------
    root : Path
    environment : dict
        Added to every user server's environment.
    extra_config : list of str
        Lines added to ``jupyterhub_config.py`` (e.g. an environment variable that depends on
        the user, as a callable of the spawner).
    admin_users : set of str
    """

    root: Path
    environment: dict = field(default_factory=dict)
    extra_config: list = field(default_factory=list)
    admin_users: set = field(default_factory=set)
    spawn_timeout_s: float = 180.0

    def __post_init__(self) -> None:
        self.root = Path(self.root)
        self.token = secrets.token_hex(32)
        self.password = secrets.token_hex(12)
        self.port, self.hub_port, self.api_port = free_port(), free_port(), free_port()
        self.url = f"http://{HOST}:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.log_path = self.root / "jupyterhub.log"

    def home(self, user: str) -> Path:
        return self.root / "home" / user

    def config_text(self) -> str:
        chp = proxy_command()
        if chp is None:
            raise RuntimeError("configurable-http-proxy is not installed (npm, see .ci/run)")
        singleuser = str(Path(sys.executable).with_name("jupyterhub-singleuser"))
        root_flag = ["--allow-root"] if os.geteuid() == 0 else []
        lines = [
            "c = get_config()  # noqa",
            f"c.JupyterHub.ip = {HOST!r}",
            f"c.JupyterHub.port = {self.port}",
            f"c.JupyterHub.hub_ip = {HOST!r}",
            f"c.JupyterHub.hub_port = {self.hub_port}",
            f"c.ConfigurableHTTPProxy.api_url = 'http://{HOST}:{self.api_port}'",
            f"c.ConfigurableHTTPProxy.command = [{chp!r}]",
            f"c.JupyterHub.db_url = 'sqlite:///{self.root / 'jupyterhub.sqlite'}'",
            f"c.JupyterHub.cookie_secret_file = {str(self.root / 'cookie_secret')!r}",
            f"c.JupyterHub.pid_file = {str(self.root / 'jupyterhub.pid')!r}",
            "c.JupyterHub.authenticator_class = 'shared-password'",
            f"c.SharedPasswordAuthenticator.user_password = {self.password!r}",
            "c.Authenticator.allow_all = True",
            f"c.Authenticator.admin_users = {sorted(self.admin_users)!r}",
            "c.JupyterHub.spawner_class = 'simple'",
            f"c.SimpleLocalProcessSpawner.home_dir_template = {str(self.home('{username}'))!r}",
            f"c.Spawner.cmd = [{singleuser!r}]",
            f"c.Spawner.args = {root_flag!r}",
            f"c.Spawner.ip = {HOST!r}",
            "c.Spawner.default_url = '/lab'",
            f"c.Spawner.start_timeout = {int(self.spawn_timeout_s)}",
            f"c.Spawner.http_timeout = {int(self.spawn_timeout_s)}",
            f"c.Spawner.environment = {dict(self.environment)!r}",
            # The Hub checks and culls nothing during a test: a test stops what it started.
            "c.JupyterHub.last_activity_interval = 30",
            # A spawn request answers at once (202) and the server starts in the background,
            # so a class's servers can be asked for all at once.
            "c.JupyterHub.tornado_settings = {'slow_spawn_timeout': 0}",
            f"c.JupyterHub.services = [{{'name': {SERVICE!r}, 'api_token': {self.token!r}}}]",
            "c.JupyterHub.load_roles = [{'name': 'roundtrip', 'scopes': "
            f"{SCOPES!r}, 'services': [{SERVICE!r}]}}]",
        ]
        return "\n".join([*lines, *self.extra_config]) + "\n"

    def start(self, timeout_s: float = 90.0) -> Hub:
        self.root.mkdir(parents=True, exist_ok=True)
        (self.root / "jupyterhub_config.py").write_text(self.config_text())
        log = open(self.log_path, "ab")
        env = dict(os.environ)
        # The proxy is a node program, the servers need the venv's scripts (nbgrader's alembic).
        bindir = str(Path(sys.executable).parent)
        env["PATH"] = os.pathsep.join([bindir, env.get("PATH", "")])
        self.proc = subprocess.Popen(
            [str(Path(bindir) / "jupyterhub"), "-f", str(self.root / "jupyterhub_config.py")],
            cwd=self.root,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
        log.close()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyterhub exited: {self.log_tail()}")
            try:
                if self.api("GET", "/")["version"]:
                    return self
            except (OSError, HubError):
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"jupyterhub did not answer within {timeout_s:.0f} s: {self.log_tail()}")

    def log_tail(self, n: int = 3000) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-n:]
        except OSError:
            return "(no log)"

    # -- requests ------------------------------------------------------------------------

    def request(
        self,
        method: str,
        path: str,
        body=None,
        *,
        token: str | None = None,
        timeout_s: float = 60.0,
        raw: bool = False,
    ):
        """``method path`` on the public URL (the proxy), as the service (or ``token``)."""
        data = None
        headers = {"Authorization": f"token {token or self.token}"}
        if body is not None:
            data = body if isinstance(body, bytes) else json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        req = urllib.request.Request(self.url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=timeout_s) as r:
                out = r.read()
        except urllib.error.HTTPError as exc:
            raise HubError(method, path, exc.code, exc.read().decode(errors="replace")) from None
        if raw:
            return out
        return json.loads(out) if out.strip() else None

    def api(self, method: str, path: str, body=None, **kw):
        """The Hub's REST API: ``/hub/api`` + ``path``."""
        return self.request(method, "/hub/api" + path, body, **kw)

    def user_api(self, user: str, method: str, path: str, body=None, **kw):
        """A user's server: ``/user/<user>`` + ``path``."""
        return self.request(method, f"/user/{user}{path}", body, **kw)

    # -- users and servers ---------------------------------------------------------------

    def add_users(self, names) -> None:
        self.api("POST", "/users", {"usernames": list(names), "admin": False})

    def spawn(self, user: str) -> None:
        """Ask for ``user``'s server (it starts in the background: :meth:`wait_ready`)."""
        try:
            self.api("POST", f"/users/{user}/server", {})
        except HubError as exc:
            if exc.status != 400 or "already running" not in exc.body:
                raise

    def wait_ready(self, user: str, timeout_s: float | None = None) -> float:
        """Wait until ``user``'s server is ready; the monotonic time it was seen ready."""
        deadline = time.monotonic() + (timeout_s or self.spawn_timeout_s)
        while time.monotonic() < deadline:
            model = self.api("GET", f"/users/{user}")
            server = model.get("servers", {}).get("")
            if server and server.get("ready"):
                return time.monotonic()
            if not model.get("pending") and not server:
                raise RuntimeError(f"{user}'s server did not start: {self.log_tail()}")
            time.sleep(0.1)
        raise TimeoutError(f"{user}'s server not ready in time: {self.log_tail()}")

    def user_token(self, user: str) -> str:
        """A token of ``user``'s own (what their browser session holds)."""
        return self.api(
            "POST", f"/users/{user}/tokens", {"note": "round trip", "expires_in": 7200}
        )["token"]

    def server_pid(self, user: str) -> int | None:
        for pid in descendants(self.proc.pid):
            c = cmdline(pid)
            if "jupyterhub-singleuser" in c and f"/user/{user}/" in _environ(
                pid, "JUPYTERHUB_SERVICE_PREFIX"
            ):
                return pid
        return None

    # -- stopping ------------------------------------------------------------------------

    def stop(self, timeout_s: float = 60.0) -> list[str]:
        """SIGINT the Hub (it stops its proxy and the servers it spawned); what is left of its
        process tree afterwards is killed and returned (empty when all went)."""
        if self.proc is None:
            return []
        tree = descendants(self.proc.pid)
        left: list[str] = []
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                left.append(f"jupyterhub {self.proc.pid} ignored SIGINT")
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        deadline = time.monotonic() + 10
        alive = [p for p in tree if _alive(p)]
        while alive and time.monotonic() < deadline:
            time.sleep(0.2)
            alive = [p for p in alive if _alive(p)]
        for p in alive:
            left.append(f"{p}: {cmdline(p)[:200]}")
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc = None
        return left


def _environ(pid: int, name: str) -> str:
    try:
        for item in Path(f"/proc/{pid}/environ").read_bytes().split(b"\0"):
            if item.startswith(name.encode() + b"="):
                return item.split(b"=", 1)[1].decode()
    except OSError:
        pass
    return ""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return False
