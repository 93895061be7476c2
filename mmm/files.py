"""Atomic file writes: every file mmm writes appears whole or not at all.

:func:`atomic_write` opens a temporary file in the target's folder; when the ``with`` block ends
without an exception the data is flushed, fsynced and moved over the target with
:func:`os.replace` (atomic on POSIX and Windows), then the folder is fsynced.  A writer killed
half-way leaves the previous file untouched (and at most a ``.<name>.*.tmp`` file behind); two
concurrent writers leave one complete file, the last one to finish.

:func:`check_output` validates an output path *before* any work is done: the folder exists and
is writable, the extension is one of the valid ones, and the target is not a directory.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import IO, Any

from .errors import InputError, OutputError

__all__ = [
    "array_checksum",
    "atomic_save",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output",
    "save_figure",
    "write_npz",
]


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows cannot open folders
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse fsync on folders
        pass
    finally:
        os.close(fd)


def _os_error(target: Path, exc: OSError) -> OutputError:
    reason = exc.strerror or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device"
    return OutputError(f"cannot write {str(target)!r}: {reason}; the previous file is unchanged")


@contextlib.contextmanager
def atomic_write(filename: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open ``filename`` for writing through a temporary file replaced atomically on success.

    Args:
        filename: the target file.
        mode: ``"wb"`` (bytes) or ``"w"`` (text, UTF-8, ``\\n`` line ends).

    Yields:
        The open temporary file.

    Raises:
        OutputError: the folder does not exist or is not writable, the target is a directory,
            or the disk is full (the previous file is unchanged in every case).
    """
    if mode not in ("wb", "w"):
        raise InputError(f"mode {mode!r}: atomic_write takes 'wb' or 'w'")
    target = Path(filename)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise OutputError(f"cannot write {str(target)!r}: it is a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except FileNotFoundError:
        raise OutputError(
            f"cannot write {str(target)!r}: folder {str(folder)!r} does not exist"
        ) from None
    except OSError as exc:
        raise _os_error(target, exc) from None
    ok = False
    try:
        kwargs: dict[str, Any] = {"encoding": "utf-8", "newline": "\n"} if mode == "w" else {}
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates the file 0600; give it the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
        ok = True
        _fsync_dir(folder)
    except OSError as exc:
        raise _os_error(target, exc) from None
    finally:
        if not ok:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def atomic_write_bytes(filename: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``filename`` atomically (:func:`atomic_write`).

    Args:
        filename: the target file.
        data: the bytes.

    Returns:
        The path written.
    """
    with atomic_write(filename, "wb") as fh:
        fh.write(data)
    return Path(filename)


def atomic_write_text(filename: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``filename`` atomically (:func:`atomic_write`).

    Args:
        filename: the target file.
        text: the text.

    Returns:
        The path written.
    """
    return atomic_write_bytes(filename, text.encode("utf-8"))


def atomic_save(filename: str | os.PathLike[str], writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``writer(fh)`` on a binary temporary file, then replace ``filename`` with it.

    For writers that take a file object (``fig.savefig(fh, format=...)``, ``np.save``).

    Args:
        filename: the target file.
        writer: writes the content into the file object it is given.

    Returns:
        The path written.
    """
    with atomic_write(filename, "wb") as fh:
        writer(fh)
    return Path(filename)


def check_output(
    filename: str | os.PathLike[str],
    extensions: Collection[str],
    what: str = "output",
    option: str = "--out",
) -> Path:
    """Check, before any work, that ``filename`` can be written as the output.

    Args:
        filename: the output file.
        extensions: the valid extensions, lower case with the dot (``(".json", ".npz")``).
        what: what the file holds (for the message).
        option: the command-line option or argument that gave it (for the message).

    Returns:
        ``filename`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: unknown extension, missing or read-only folder, or an existing directory.
    """
    p = Path(filename)
    if p.is_dir():
        raise OutputError(f"{option} {str(p)!r} is a directory; give a {what} file name")
    if p.suffix.lower() not in extensions:
        raise OutputError(
            f"{option} {str(p)!r}: unknown extension {p.suffix or '(none)'!r} for a {what}; "
            f"valid: {', '.join(sorted(extensions))}"
        )
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"{option} {str(p)!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {str(p)!r}: folder {str(folder)!r} is not writable")
    if p.exists() and not os.access(p, os.W_OK) and not os.access(folder, os.W_OK):
        raise OutputError(f"{option} {str(p)!r} exists and is not writable")  # pragma: no cover
    return p


def write_npz(fh: IO[bytes], arrays: dict[str, Any], compress: bool = False) -> None:
    """Write ``arrays`` as a ``.npz`` archive whose bytes depend only on the arrays.

    :func:`numpy.savez` stamps each member with the current time; this writer uses a fixed
    date (1980-01-01), sorted member names and no pickles, so the same arrays give the same
    bytes.  :func:`numpy.load` reads the result.

    Args:
        fh: a binary file open for writing.
        arrays: name -> array (numbers or strings; no objects).
        compress: deflate the members (as :func:`numpy.savez_compressed`).
    """
    import io
    import zipfile

    import numpy as np

    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(fh, "w", compression=method) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())


def array_checksum(arrays: dict[str, Any], order: Collection[str]) -> str:
    """SHA-256 of named arrays, as ``"sha256:<hex>"``: each array's name, shape and float64
    little-endian C-order bytes, in ``order``.  Text files that write floats with ``repr``
    (JSON, the CSV plans) round-trip exactly, so the checksum of the values read back matches.

    Args:
        arrays: name -> array of numbers.
        order: the names to include, in this order.

    Returns:
        ``"sha256:"`` followed by 64 hex digits.
    """
    import hashlib

    import numpy as np

    h = hashlib.sha256()
    for name in order:
        a = np.ascontiguousarray(np.asarray(arrays[name], dtype="<f8"))
        h.update(f"{name}{list(a.shape)}".encode())
        h.update(a.tobytes())
    return "sha256:" + h.hexdigest()


def save_figure(fig: Any, filename: str | os.PathLike[str], **kwargs: Any) -> Path:
    """``fig.savefig`` through :func:`atomic_write` (format from the extension).

    Args:
        fig: a matplotlib figure.
        filename: the image file (``.png``, ``.pdf``, ``.svg``, ...).
        **kwargs: passed to ``savefig`` (``dpi``, ...).

    Returns:
        The path written.
    """
    fmt = Path(filename).suffix.lstrip(".").lower() or "png"
    return atomic_save(filename, lambda fh: fig.savefig(fh, format=fmt, **kwargs))
