"""Where Meshcat commands go: a server process this package owns, or a recorder for HTML.

- :class:`LocalServer` starts Meshcat's web/ZeroMQ bridge as a child process whose
  web server listens on ``host`` only (127.0.0.1 by default; Meshcat's own launcher
  listens on every interface) and reports the port it actually bound. It is ended by
  :meth:`LocalServer.close`, at interpreter exit, and on SIGTERM/SIGINT once
  :func:`stop_on_signals` is installed — never left orphaned holding its ports.
- :class:`RecordingWindow` takes the same commands without any server and writes a
  self-contained HTML page of the scene (the way Meshcat's server builds its static
  page), with room for extra HTML beside the 3-D view.

Run ``python -m crusher_pin.view.meshcat_backend --host 127.0.0.1`` to start a bare server.
"""

from __future__ import annotations

import atexit
import base64
import os
import signal
import subprocess
import sys
from pathlib import Path

from ..errors import ConfigurationError, CrusherError

_STARTED: list[LocalServer] = []


class LocalServer:
    """A Meshcat server child process bound to ``host`` [default 127.0.0.1]."""

    def __init__(self, host: str = "127.0.0.1", timeout: float = 30.0) -> None:
        import tempfile

        #: the page /crusher serves (the 3-D view with the side panel), written by the viewer
        self.page_dir = Path(tempfile.mkdtemp(prefix="crusher_pin_view_"))
        self.page = self.page_dir / "crusher.html"
        args = [sys.executable, "-u", "-m", "crusher_pin.view.meshcat_backend", "--host", host,
                "--page", str(self.page)]
        self.host = host
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True)
        self.zmq_url = self.web_url = None
        try:
            for _ in range(200):
                line = self.proc.stdout.readline().decode("utf-8", "replace").strip()
                if line.startswith("zmq_url="):
                    self.zmq_url = line.split("=", 1)[1]
                elif line.startswith("web_url="):
                    self.web_url = line.split("=", 1)[1]
                    break
                if not line and self.proc.poll() is not None:
                    break
        finally:
            if self.web_url is None:
                err = self.proc.stderr.read().decode("utf-8", "replace").strip().splitlines()
                self.close()
                raise CrusherError(f"the Meshcat server did not start on {host}: "
                                   f"{err[-1] if err else 'no output'}")
        _STARTED.append(self)

    @property
    def page_url(self) -> str:
        """The page with the 3-D view and the run's side panel (``/crusher``)."""
        return self.web_url.split("/static")[0].rstrip("/") + "/crusher"

    def write_page(self, side: str, script: str) -> None:
        """Set what ``/crusher`` shows beside the live view: ``side`` (HTML) and ``script``
        (run with ``viewer`` bound to the live viewer)."""
        tmp = self.page.with_suffix(".tmp")
        tmp.write_text(live_page(side, script))
        tmp.replace(self.page)

    @property
    def port(self) -> int:
        """The web server's port (Meshcat takes the first free one from 7000)."""
        return int(self.web_url.rstrip("/").split(":")[-1].split("/")[0])

    def close(self) -> None:
        """End the server (and anything it started) and remove its page folder; idempotent."""
        import shutil

        shutil.rmtree(self.page_dir, ignore_errors=True)
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:  # pragma: no cover - already gone
                pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:  # pragma: no cover - a stuck server
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
        if self in _STARTED:
            _STARTED.remove(self)


@atexit.register
def _close_all() -> None:
    for server in list(_STARTED):
        server.close()


def stop_on_signals() -> None:
    """Turn SIGTERM (and SIGINT) into a normal exit, so that servers are closed."""
    def handler(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def scene_commands(tree) -> list[bytes]:
    """A Meshcat scene tree as packed commands: every object, property and transform in tree
    order, then the animations. Meshcat's own server replays an animation where it hangs in the
    tree (at the root), before the objects below it exist, and a browser then drops the tracks
    bound to their materials: the legs' force colours. Both the live server
    (:func:`main`) and the HTML export send this order."""
    from meshcat.servers.tree import walk

    out, animations = [], []
    for node in walk(tree):
        if node.object is not None:
            out.append(node.object)
        out.extend(node.properties)
        if node.transform is not None:
            out.append(node.transform)
        if node.animation is not None:
            animations.append(node.animation)
    return out + animations


class RecordingWindow:
    """A Meshcat window with no server: it keeps the scene tree the commands build and
    writes it as a static HTML page (:meth:`html`)."""

    web_url = None

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        """Apply one Meshcat command to the recorded scene (as the server does)."""
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        cmd = data["type"]
        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        node = find_node(self.tree, path)
        if cmd == "set_transform":
            node.transform = packed
        elif cmd == "set_object":
            node.object, node.properties = packed, []
        elif cmd == "set_property":
            node.properties.append(packed)
        elif cmd == "set_animation":
            node.animation = packed
        elif cmd == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()

    def commands(self) -> list[bytes]:
        """The recorded scene as packed commands, in :func:`scene_commands` order."""
        return scene_commands(self.tree)

    def html(self, head: str = "", side: str = "", script: str = "") -> str:
        """A self-contained page: the 3-D view, an optional ``side`` panel (HTML) to its right,
        and ``script`` run after the scene has loaded (the ``viewer`` variable holds it)."""
        import meshcat

        js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()
        # decoded synchronously, in order: an animation must find the objects it drives
        commands = "".join(f'run("{base64.b64encode(c).decode()}");\n' for c in self.commands())
        pane = "calc(100vw - 420px)" if side else "100vw"
        gui_css = ".dg.main { right: 420px !important; }" if side else ""  # controls over the view
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>crusher-pin</title>{head}
<style>
body {{ margin: 0; font-family: sans-serif; display: flex; }}
#meshcat-pane {{ width: {pane}; height: 100vh; overflow: hidden; position: relative; }}
#side {{ width: 420px; height: 100vh; overflow-y: auto; padding: 8px; box-sizing: border-box; }}
{gui_css}
</style></head>
<body>
<div id="meshcat-pane"></div>
{f'<div id="side">{side}</div>' if side else ''}
<script>{js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
function run(b64) {{
  viewer.handle_command_bytearray(Uint8Array.from(atob(b64), c => c.charCodeAt(0)));
}}
{commands}
</script>
<script>{script}</script>
</body>
</html>
"""


def main(argv: list[str] | None = None) -> int:
    """Serve Meshcat with its web server on --host only; print zmq_url= and web_url=."""
    import argparse

    import tornado.web
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--page", default=None, help="the HTML file /crusher serves")
    args = ap.parse_args(argv)

    class Page(tornado.web.RequestHandler):
        def get(self):  # noqa: D102 - read at every request: the viewer rewrites it
            path = Path(args.page) if args.page else None
            self.set_header("Cache-Control", "no-store")
            self.write(path.read_text() if path and path.is_file()
                       else live_page("<p>no run is being shown</p>", ""))

    class Bridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            app.add_handlers(r".*", [(r"/crusher", Page)])
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=self.host, **kw)
            return app

        def send_scene(self, websocket):  # noqa: D102 - animations last (scene_commands)
            for command in scene_commands(self.tree):
                websocket.write_message(command, binary=True)

    bridge = Bridge(host=args.host)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


def live_page(side: str, script: str) -> str:
    """The live page: Meshcat's own page (``/static/``) in a frame on the left, ``side`` on
    the right, ``script`` run once the frame's viewer exists (as ``viewer``)."""
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>crusher-pin (live)</title>
<style>
body {{ margin: 0; font-family: sans-serif; display: flex; }}
#view {{ width: calc(100vw - 420px); height: 100vh; border: 0; }}
#side {{ width: 420px; height: 100vh; overflow-y: auto; padding: 8px; box-sizing: border-box; }}
</style></head>
<body>
<iframe id="view" src="/static/"></iframe>
<div id="side">{side}</div>
<script>
(function wait() {{
  const w = document.getElementById("view").contentWindow;
  if (!w || !w.viewer) {{ setTimeout(wait, 100); return; }}
  const viewer = w.viewer;
  {script}
}})();
</script>
</body>
</html>
"""


def check_host(host: str) -> str:
    """A host name or address to bind to: refuses empty and whitespace-laden values."""
    if not isinstance(host, str) or not host or any(c.isspace() for c in host):
        raise ConfigurationError(f"--host {host!r} is not a host name or address")
    return host


if __name__ == "__main__":
    raise SystemExit(main())
