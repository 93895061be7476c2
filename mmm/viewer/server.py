"""meshcat's zmq/websocket server bound to one address (``python -m mmm.viewer.server``).

meshcat's own ``meshcat.servers.zmqserver`` prints ``127.0.0.1`` but its web server listens on
every interface.  This launcher binds both the web server and the zmq socket to ``--host``
(default 127.0.0.1, this machine only) and serves on ``--port`` (default: the first free port
from 7000); it prints ``zmq_url=...`` and ``web_url=...`` like meshcat's.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_HOST", "main"]

DEFAULT_HOST = "127.0.0.1"


def _bridge_class() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

    import tornado.routing
    import tornado.web

    class Page(tornado.web.RequestHandler):
        """The page at ``/static/``: the bridge's ``mmm_page``, or meshcat's own."""

        def initialize(self, bridge: Any, fallback: str) -> None:
            self.bridge, self.fallback = bridge, fallback

        def get(self) -> None:
            self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
            self.set_header("Content-Type", "text/html; charset=utf-8")
            page = self.bridge.mmm_page
            self.write(page if page is not None else self.fallback)

    class Bridge(ZMQWebSocketBridge):
        """meshcat's bridge whose web server listens on ``host`` only and serves mmm's page."""

        mmm_page: str | None = None

        def make_app(self) -> Any:
            from meshcat.servers.zmqserver import VIEWER_HTML, VIEWER_ROOT

            app = super().make_app()
            fallback = (Path(VIEWER_ROOT) / VIEWER_HTML).read_text()
            # before meshcat's static handler: the page itself; its script files stay meshcat's
            app.wildcard_router.rules.insert(
                0,
                tornado.routing.Rule(
                    tornado.routing.PathMatches(r"/static/(?:index\.html)?$"),
                    Page,
                    {"bridge": self, "fallback": fallback},
                ),
            )
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=self.host, **kw)
            return app

        def handle_zmq(self, frames: list[bytes]) -> None:
            if frames[0] == b"mmm_page":
                self.mmm_page = frames[2].decode() if len(frames) == 3 else None
                self.zmq_socket.send(b"ok")
                return
            super().handle_zmq(frames)

    return Bridge


def main(argv: Sequence[str] | None = None) -> int:
    """Run the server until interrupted.

    Args:
        argv: ``--host ADDRESS`` and ``--port PORT`` (default: ``sys.argv[1:]``).

    Returns:
        The exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m mmm.viewer.server", description=__doc__)
    p.add_argument("--host", default=DEFAULT_HOST, help="address to listen on")
    p.add_argument("--port", type=int, default=None, help="web port (default: first free)")
    args = p.parse_args(argv)
    bridge = _bridge_class()(host=args.host, port=args.port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
