"""meshcat's server, listening on 127.0.0.1 only: a script :mod:`pbpf_lab.viewer.live` runs.

meshcat 0.3.2's server binds its ZeroMQ socket to 127.0.0.1 but its HTTP/websocket server to
every interface (``app.listen(port)`` with no address: 0.0.0.0 and [::]), which would show a
student's scene to the whole network, and meshcat's command line has no option to change it.
This script runs the same bridge with the listen pinned to 127.0.0.1, prints the two URLs as
meshcat's own server does (``zmq_url=...``, ``web_url=...``), and then:

- stops when its standard input closes, that is when the process that started it exits,
  however it exits (a kernel killed hard by nbval included): it is never orphaned;
- sends its standard output to /dev/null, since nobody reads that pipe any more and a full
  pipe would block the server.

It is run by path (``python -u _server.py``), not as ``-m pbpf_lab.viewer._server``, so that
it does not import pbpf_lab, numpy or matplotlib: it starts in about 0.3 s.
"""

import os
import sys

HOST = "127.0.0.1"


def _stop_on_eof(ioloop) -> None:
    # Blocks until the parent closes our stdin or dies (the kernel closes its pipe end).
    try:
        while sys.stdin.buffer.read(4096):
            pass
    except (OSError, ValueError):
        pass
    ioloop.add_callback(ioloop.stop)


def main() -> None:
    # Run by path, this folder heads sys.path: drop it, so that no sibling module can shadow
    # a top-level one meshcat imports.
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]
    import threading
    import warnings

    with warnings.catch_warnings():
        # meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq >= 17 deprecates.
        warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning)
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):
        """meshcat's bridge whose HTTP/websocket server listens on 127.0.0.1 only."""

        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_on_loopback(port, **kwargs):
                kwargs["address"] = HOST
                return listen(port, **kwargs)

            # The bridge calls app.listen(port) while it looks for a free port (7000, 7001, ...).
            app.listen = listen_on_loopback
            return app

    bridge = LoopbackBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    threading.Thread(target=_stop_on_eof, args=(bridge.ioloop,), daemon=True).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
