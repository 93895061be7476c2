"""Files bundled with mmm: the arm descriptions of ``urdf/``.

The repository's ``urdf/`` folder is installed as the package ``mmm.urdf`` (see pyproject.toml),
so ``bundled("paper_4dof.urdf")`` works from a source checkout, an editable install and a wheel.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..errors import MissingFileError

__all__ = ["bundled", "bundled_names"]

_REPO_URDF = Path(__file__).resolve().parents[2] / "urdf"
# installed from a wheel: the files sit in mmm/urdf/ (a namespace package, no __init__.py, so
# importlib.resources gives a MultiplexedPath whose str() is not a folder)
_WHEEL_URDF = Path(__file__).resolve().parents[1] / "urdf"


def _folder() -> Path:
    for folder in (_WHEEL_URDF, _REPO_URDF):
        if folder.is_dir():
            return folder
    return Path(str(resources.files("mmm.urdf")))


def bundled_names() -> list[str]:
    """Names of the bundled arm description files.

    Returns:
        The sorted file names (``.urdf`` and ``.toml``) of the bundled ``urdf/`` folder.
    """
    return sorted(p.name for p in _folder().iterdir() if p.suffix in (".urdf", ".toml"))


def bundled(name: str) -> Path:
    """Path of a bundled file, e.g. ``bundled("paper_4dof.urdf")``.

    Args:
        name: the file name (one of :func:`bundled_names`).

    Returns:
        The file's path.

    Raises:
        MissingFileError: no bundled file has that name.
    """
    path = _folder() / name
    if not path.is_file():
        raise MissingFileError(f"no bundled file {name!r}; bundled: {bundled_names()}")
    return path
