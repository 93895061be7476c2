"""Screenshots of exported viewer pages with headless Chromium (tests, README images).

``python -m mmm.viewer.browser page.html shot.png [--budget MS]`` renders a page written by
``mmm.view(..., html=...)`` after ``MS`` ms of (virtual) animation time.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from ..errors import BrowserError, InternalError

__all__ = ["find_chromium", "screenshot"]

_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable.

    Returns:
        The first of ``chromium``, ``chromium-browser``, ``google-chrome`` and
        ``google-chrome-stable`` found on ``PATH``, or ``None``.
    """
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(
    html: str | os.PathLike[str],
    png: str | os.PathLike[str],
    budget_ms: int = 3000,
    size: Sequence[int] = (1024, 768),
    timeout: float = 30.0,
    chromium: str | None = None,
    attempts: int = 3,
) -> Path:
    """Render ``html`` (a page file, or the URL of a live viewer) headless and write a PNG to
    ``png`` (flags known to work without a GPU).

    ``budget_ms``: virtual time given to the page before the shot (the animation plays in it).
    A Chromium that hangs (seen on a loaded machine) is killed after ``timeout`` s and tried
    again, ``attempts`` times in all.

    Args:
        html: a page file, or an ``http://``, ``https://`` or ``file://`` URL.
        png: the PNG file to write (its folder is created).
        budget_ms: virtual animation time before the shot, ms.
        size: window width and height, pixels.
        timeout: seconds after which a hanging Chromium is killed.
        chromium: the Chromium executable (default: :func:`find_chromium`).
        attempts: tries in all.

    Returns:
        The absolute path of the PNG written.

    Raises:
        BrowserError: no Chromium, or no screenshot after ``attempts`` tries.
    """
    for attempt in range(attempts):
        try:
            return _screenshot(html, png, budget_ms, size, timeout, chromium)
        except BrowserError:
            if attempt == attempts - 1:
                raise
    raise InternalError("screenshot: no attempt was made")  # pragma: no cover


def _screenshot(
    html: str | os.PathLike[str],
    png: str | os.PathLike[str],
    budget_ms: int,
    size: Sequence[int],
    timeout: float,
    chromium: str | None,
) -> Path:
    exe = chromium or find_chromium()
    if exe is None:
        raise BrowserError(f"no Chromium found (looked for {', '.join(_NAMES)})")
    if isinstance(html, str) and html.startswith(("http://", "https://", "file://")):
        url = html
    else:
        url = Path(html).resolve().as_uri()
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    if png.exists():
        png.unlink()
    with tempfile.TemporaryDirectory(prefix="mmm-chromium-") as profile:
        cmd = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--virtual-time-budget={int(budget_ms)}",
            f"--screenshot={png}",
            f"--window-size={int(size[0])},{int(size[1])}",
            url,
        ]
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        try:
            _, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            import signal

            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise BrowserError(f"Chromium did not finish within {timeout} s") from None
    if not png.is_file():
        tail = err.decode(errors="replace").strip().splitlines()[-3:]
        raise BrowserError(f"Chromium wrote no screenshot (status {proc.returncode}): {tail}")
    return png


def _main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mmm.viewer.browser", description=__doc__)
    p.add_argument("html")
    p.add_argument("png")
    p.add_argument("--budget", type=int, default=3000, help="virtual time, ms")
    p.add_argument("--size", type=int, nargs=2, default=(1024, 768))
    args = p.parse_args(argv)
    print(screenshot(args.html, args.png, args.budget, args.size))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())
