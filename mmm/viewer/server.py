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
from typing import Any

__all__ = ["DEFAULT_HOST", "main"]

DEFAULT_HOST = "127.0.0.1"


def _bridge_class() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class Bridge(ZMQWebSocketBridge):
        """meshcat's bridge whose web server listens on ``host`` only."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=self.host, **kw)
            return app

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
