"""Run a notebook in a kernel of a user's Jupyter server, as JupyterLab's Run All does: over
the server's REST API (a session for the notebook) and its kernel websocket, through the Hub's
proxy.

Run All queues every code cell; like JupyterLab, an error stops the run (the kernel aborts
what is queued after it). The outputs come back as nbformat outputs, so the notebook can be
saved with them as JupyterLab would save it.
"""

from __future__ import annotations

import json
import time
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from urllib.parse import quote

from jupyter_server.services.kernels.connection.base import deserialize_binary_message
from websockets.sync.client import connect


@dataclass
class CellRun:
    """One cell's run: its status (``ok``, ``error``, ``aborted``) and outputs."""

    status: str
    outputs: list = field(default_factory=list)
    seconds: float = 0.0


def _msg(msg_type: str, content: dict, session: str) -> dict:
    return {
        "header": {
            "msg_id": uuid.uuid4().hex,
            "msg_type": msg_type,
            "username": "roundtrip",
            "session": session,
            "date": datetime.now(timezone.utc).isoformat(),
            "version": "5.3",
        },
        "parent_header": {},
        "metadata": {},
        "content": content,
        "channel": "shell",
        "buffers": [],
    }


def _output(msg: dict) -> dict | None:
    t, c = msg["msg_type"], msg["content"]
    if t == "stream":
        return {"output_type": "stream", "name": c["name"], "text": c["text"]}
    if t in ("display_data", "execute_result"):
        out = {"output_type": t, "data": c["data"], "metadata": c.get("metadata", {})}
        if t == "execute_result":
            out["execution_count"] = c.get("execution_count")
        return out
    if t == "error":
        return {
            "output_type": "error",
            "ename": c["ename"],
            "evalue": c["evalue"],
            "traceback": c["traceback"],
        }
    return None


class RemoteKernel:
    """A session for ``path`` in ``user``'s server (a kernel started there), and its channels.

    Parameters
    ----------
    hub : tests.hub._hub.Hub
    user : str
    path : str
        The notebook's path in the server (its kernel runs in its folder).
    token : str, optional
        Whose requests these are (default: the Hub's service token, allowed every server).
    """

    def __init__(self, hub, user: str, path: str, token: str | None = None):
        self.hub, self.user, self.path, self.token = hub, user, path, token
        model = hub.user_api(
            user,
            "POST",
            "/api/sessions",
            {
                "path": path,
                "name": path.rsplit("/", 1)[-1],
                "type": "notebook",
                "kernel": {"name": "python3"},
            },
            token=token,
        )
        self.session_id, self.kernel_id = model["id"], model["kernel"]["id"]
        self.session = uuid.uuid4().hex
        ws = hub.url.replace("http://", "ws://", 1)
        # Entered as a context manager (websockets 17.1 warns about a bare connect()); left
        # in close().
        self._connection = connect(
            f"{ws}/user/{user}/api/kernels/{self.kernel_id}/channels?session_id={self.session}",
            additional_headers={"Authorization": f"token {token or hub.token}"},
            max_size=None,
            open_timeout=60,
        )
        self.ws = self._connection.__enter__()

    def close(self) -> None:
        """Close the channels and shut the kernel down (the session deleted)."""
        try:
            self._connection.__exit__(None, None, None)
        finally:
            self.hub.user_api(
                self.user, "DELETE", f"/api/sessions/{quote(self.session_id)}", token=self.token
            )

    def __enter__(self) -> RemoteKernel:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run_all(self, sources: list[str], timeout_s: float = 900.0) -> list[CellRun]:
        """Queue every source at once (Run All) and collect each one's outputs."""
        ids = []
        for src in sources:
            m = _msg(
                "execute_request",
                {
                    "code": src,
                    "silent": False,
                    "store_history": True,
                    "user_expressions": {},
                    "allow_stdin": False,
                    "stop_on_error": True,
                },
                self.session,
            )
            ids.append(m["header"]["msg_id"])
            self.ws.send(json.dumps(m))
        runs = {i: CellRun("queued") for i in ids}
        idle, replied = set(), {}
        started = {}
        deadline = time.monotonic() + timeout_s
        while len(idle) < len(ids) or len(replied) < len(ids):
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"Run All in {self.user}'s kernel took over {timeout_s:.0f} s")
            frame = self.ws.recv(timeout=left)
            # Messages with buffers (a widget's picture) come as binary frames.
            msg = (
                deserialize_binary_message(frame) if isinstance(frame, bytes) else json.loads(frame)
            )
            parent = msg.get("parent_header", {}).get("msg_id")
            if parent not in runs:
                continue
            t = msg["msg_type"]
            if t == "status" and msg["content"]["execution_state"] == "busy":
                started[parent] = time.monotonic()
            elif t == "status" and msg["content"]["execution_state"] == "idle":
                idle.add(parent)
                if parent in started:
                    runs[parent].seconds = time.monotonic() - started[parent]
            elif t == "execute_reply":
                replied[parent] = msg["content"]["status"]
                runs[parent].status = msg["content"]["status"]
            elif (out := _output(msg)) is not None:
                runs[parent].outputs.append(out)
        return [runs[i] for i in ids]
