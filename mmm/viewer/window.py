"""Meshcat windows without a long-lived server.

:class:`RecordingWindow` stands in for ``meshcat.visualizer.ViewerWindow``: it keeps the scene
tree exactly as meshcat's zmq server does and writes the same standalone HTML page
(``static_html``), with no process and no network.  :class:`ServerWindow` starts meshcat's zmq
server for a live view, replays a recorded scene into it and stops the whole server process
group on :meth:`ServerWindow.close` (and at interpreter exit).
"""

from __future__ import annotations

import atexit
import base64
import html
import os
import signal
import subprocess
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any, cast

import umsgpack

__all__ = ["RecordingWindow", "ServerWindow"]

_HTML = """<!DOCTYPE html>
<html>
  <head><meta charset=utf-8><title>{title}</title></head>
  <body>
    <div id="meshcat-pane"></div>
{overlay}
{viewer_script}
    <script>
      var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
      // an orthographic camera keeps the window's aspect ratio (its half-height is camera.top)
      var mmmRender = viewer.render.bind(viewer);
      viewer.render = function () {{
        var c = viewer.camera, el = viewer.dom_element;
        if (c && c.isOrthographicCamera && el.clientHeight > 0) {{
          var a = el.clientWidth / el.clientHeight;
          c.left = -c.top * a; c.right = c.top * a;
        }}
        mmmRender();
      }};
      // every recorded command, applied synchronously and in order while the page loads (no
      // pending fetch: a headless browser's virtual clock can then settle)
      function mmmApply(uri) {{
        var bytes = atob(uri.slice(uri.indexOf(",") + 1));
        var data = new Uint8Array(bytes.length);
        for (var i = 0; i < bytes.length; i++) data[i] = bytes.charCodeAt(i);
        viewer.handle_command_bytearray(data);
      }}
{commands}
      // the time readout, and '#t=SECONDS' in the URL: show that moment, paused (tests and
      // screenshots drive the animation's time explicitly, whatever the browser's clock does)
      function mmmTime() {{ return viewer.animator ? viewer.animator.time : 0; }}
      function mmmSeek(t) {{
        var an = viewer.animator;
        if (!an || an.actions.length === 0) return;
        an.play(); an.pause(); an.seek(t); an.display_progress(t);
      }}
      var mmmHash = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
      if (mmmHash) mmmSeek(parseFloat(mmmHash[1]));
      var mmmClock = document.getElementById("mmm-time");
      function mmmTick() {{
        if (mmmClock) mmmClock.textContent = mmmTime().toFixed(2);
      }}
      mmmTick();
      setInterval(mmmTick, 100);
    </script>
    <style>
      body {{margin: 0; }}
      #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
      #mmm-overlay {{ position: absolute; left: 10px; top: 10px; z-index: 10;
        font: 13px/1.35 sans-serif; color: #222; background: rgba(255, 255, 255, 0.85);
        border: 1px solid #bbb; border-radius: 4px; padding: 6px 9px; pointer-events: none; }}
      #mmm-overlay .mmm-title {{ font-weight: bold; margin-bottom: 3px; }}
      #mmm-overlay .mmm-key {{ display: inline-block; width: 18px; height: 0; margin-right: 6px;
        vertical-align: middle; border-top: 3px solid; }}
      #mmm-overlay .mmm-swatch {{ display: inline-block; width: 14px; height: 10px;
        margin: 0 8px 0 2px; vertical-align: middle; }}
    </style>
    <script id="embedded-json"></script>
  </body>
</html>
"""


_CONNECT_JS = """      try {
        viewer.connect();
      } catch (e) {
        console.info("Not connected to the MeshCat websocket server: ", e);
      }
"""


def _viewer_js() -> str:
    import meshcat

    root = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return root.read_text()


def _command_js(data: bytes) -> str:
    return (
        'mmmApply("data:application/octet-binary;base64,'
        + base64.b64encode(data).decode()
        + '");\n'
    )


class _Node(dict[str, "_Node"]):
    __slots__ = ("animation", "object", "properties", "transform")

    def __init__(self) -> None:
        super().__init__()
        self.object: bytes | None = None
        self.properties: list[bytes] = []
        self.transform: bytes | None = None
        self.animation: bytes | None = None

    def find(self, path: Sequence[str]) -> _Node:
        node = self
        for part in path:
            node = node.setdefault(part, _Node())
        return node

    def walk(self) -> Iterator[_Node]:
        yield self
        for child in self.values():
            yield from child.walk()


class RecordingWindow:
    """An in-process meshcat window: records commands like meshcat's server does.

    ``commands`` keeps every raw message in order (to replay into a live server).

    Args:
        title: the title of the exported page.
        overlay: HTML shown over the scene in the exported page (the legend and readouts;
            an element ``id="mmm-time"`` shows the animation's time, s).
    """

    web_url = ""

    def __init__(self, title: str = "mmm", overlay: str = "") -> None:
        self.title = title
        self.overlay = overlay
        self.tree = _Node()
        self.commands: list[tuple[bytes, bytes, bytes]] = []

    def send(self, command: Any) -> None:
        """Record a meshcat command and apply it to the scene tree.

        Args:
            command: a ``meshcat.commands`` object (``set_object``, ``set_transform``,
                ``set_property``, ``set_animation`` or ``delete``).
        """
        data = command.lower()
        frames = (data["type"].encode(), data["path"].encode(), umsgpack.packb(data))
        self.commands.append(frames)
        cmd = data["type"]
        path = [p for p in data["path"].split("/") if p]
        packed = frames[2]
        if cmd == "set_transform":
            self.tree.find(path).transform = packed
        elif cmd == "set_object":
            node = self.tree.find(path)
            node.object = packed
            node.properties = []
        elif cmd == "set_property":
            self.tree.find(path).properties.append(packed)
        elif cmd == "set_animation":
            self.tree.find(path).animation = packed
        elif cmd == "delete":
            if path:
                self.tree.find(path[:-1]).pop(path[-1], None)
            else:
                self.tree = _Node()

    def get_scene(self) -> str:
        """The standalone HTML page of the scene (meshcat's static export).

        Returns:
            The page's HTML text (it embeds meshcat's viewer script and the scene).
        """
        parts = []
        for node in self.tree.walk():
            if node.object is not None:
                parts.append(_command_js(node.object))
            parts.extend(_command_js(p) for p in node.properties)
            if node.transform is not None:
                parts.append(_command_js(node.transform))
            if node.animation is not None:
                parts.append(_command_js(node.animation))
        return _HTML.format(
            title=html.escape(self.title),
            overlay=self.overlay,
            viewer_script="    <script>\n" + _viewer_js() + "\n    </script>",
            commands="".join(parts),
        )

    def live_page(self) -> str:
        """The page a live server shows (:class:`ServerWindow`): the exported page's legend,
        readouts and camera handling, with the scene streamed from the server
        (``viewer.connect()``) instead of embedded.

        Returns:
            The page's HTML text (it loads meshcat's viewer script from the server).
        """
        return _HTML.format(
            title=html.escape(self.title),
            overlay=self.overlay,
            viewer_script='    <script type="text/javascript" src="main.min.js"></script>',
            commands=_CONNECT_JS,
        )

    def open(self) -> RecordingWindow:  # pragma: no cover - there is nothing to open
        """Nothing to open (meshcat's window interface).

        Returns:
            This window.
        """
        return self


# Strong references: a live viewer stays up when its View is dropped (REPL use), until
# close() or interpreter exit.
_LIVE: set[ServerWindow] = set()


def _close_all() -> None:
    for w in list(_LIVE):
        w.close()


atexit.register(_close_all)


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Linux: ask the kernel to SIGTERM the server when its parent dies (even by a signal)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ServerWindow:
    """meshcat's zmq/websocket server in its own process group, fed by a recorded scene.

    ``web_url`` is the page to open, ``pid`` the server's process id.  :meth:`close` stops the
    server's whole process group (it is the group leader) and waits for it.

    The server (:mod:`mmm.viewer.server`) listens on ``host`` only: 127.0.0.1 by default,
    this machine; ``"0.0.0.0"`` for every interface.

    Args:
        timeout: seconds to wait for the server's answer to each message.
        host: the address the web server and the zmq socket listen on.
        port: the web port (``None``: the first free one from 7000).
        page: the HTML served at ``web_url`` (e.g. :meth:`RecordingWindow.live_page`, with
            mmm's legend and readouts); ``None``: meshcat's own page.

    Raises:
        RuntimeError: the server exited before telling its URLs.
    """

    def __init__(
        self,
        timeout: float = 20.0,
        host: str = "127.0.0.1",
        port: int | None = None,
        page: str | None = None,
    ) -> None:
        import zmq

        env = dict(os.environ)
        import meshcat

        env["PYTHONPATH"] = os.pathsep.join(
            [str(Path(meshcat.__file__).parents[1]), env.get("PYTHONPATH", "")]
        )
        # the launcher runs as a script: it imports meshcat only, not mmm
        server = str(Path(__file__).resolve().with_name("server.py"))
        cmd = [sys.executable, "-u", server, "--host", str(host)]
        if port is not None:
            cmd += ["--port", str(int(port))]
        self.proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self.pid = self.proc.pid
        _LIVE.add(self)
        stdout = cast("IO[bytes]", self.proc.stdout)  # stdout=PIPE: never None
        try:
            zmq_url: str | None = None
            web_url: str | None = None
            while zmq_url is None or web_url is None:
                line = stdout.readline().decode().strip()
                if not line and self.proc.poll() is not None:
                    raise RuntimeError(
                        f"the meshcat server exited with status {self.proc.returncode}"
                    )
                if line.startswith("zmq_url="):
                    zmq_url = line.split("=", 1)[1]
                elif line.startswith("web_url="):
                    web_url = line.split("=", 1)[1]
            self.zmq_url, self.web_url = zmq_url, web_url
            # pyzmq's generic Context/Socket types are not needed here (sockets close to None)
            self._ctx: Any = zmq.Context.instance()
            self.socket = self._ctx.socket(zmq.REQ)
            self.socket.setsockopt(zmq.LINGER, 0)
            self.socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
            self.socket.connect(zmq_url)
            if page is not None:
                self.replay([(b"mmm_page", b"", page.encode())])
        except BaseException:
            self.close()
            raise

    def replay(self, commands: Iterable[tuple[bytes, bytes, bytes]]) -> None:
        """Send recorded messages to the server, in order.

        Args:
            commands: ``(type, path, data)`` messages, e.g. :attr:`RecordingWindow.commands`.
        """
        for frames in commands:
            self.socket.send_multipart(list(frames))
            self.socket.recv()

    def send(self, command: Any) -> None:
        """Send one meshcat command to the server.

        Args:
            command: a ``meshcat.commands`` object.
        """
        data = command.lower()
        self.replay([(data["type"].encode(), data["path"].encode(), umsgpack.packb(data))])

    @property
    def alive(self) -> bool:
        """Whether the server process is running."""
        return self.proc.poll() is None

    def close(self) -> None:
        """Stop the server and everything it started; idempotent."""
        sock = getattr(self, "socket", None)
        if sock is not None:
            sock.close(linger=0)
            self.socket = None
        if self.proc.poll() is None:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.proc.wait(timeout=5)
                    break
                except subprocess.TimeoutExpired:
                    continue
        else:
            # the leader is gone; make sure no member of its group is left behind
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        _LIVE.discard(self)
