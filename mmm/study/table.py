"""The sweep's tidy table: one row per task x simulation run, written atomically.

Columns: ``task_id``, ``task_index``, ``run_index``, the inputs (``arm``, ``override.<key>``,
``path.<key>``, ``plan.<key>``, ``strategy``, ``sim.<key>``), the metrics (SI units in the
names, :data:`~mmm.sweep.spec.METRICS`) and ``error`` (empty when the row succeeded, else one
line: the exception's type and message).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["read_table", "to_frame", "write_table"]


def to_frame(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """The rows as a table in the spec's order (task, then run)."""
    import pandas as pd

    df = pd.DataFrame(list(rows))
    if len(df) == 0:
        return pd.DataFrame(columns=["task_id", "task_index", "run_index", "error"])
    df = df.sort_values(["task_index", "run_index"], kind="stable").reset_index(drop=True)
    df["error"] = df["error"].fillna("").astype(str)
    return df


def write_table(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write ``df`` to ``path`` (``.parquet`` or ``.csv``) atomically: a temporary file in the
    same folder, flushed and fsynced, then renamed over the target (a reader never sees a
    partial file; of two concurrent writers one complete file remains)."""
    path = Path(path)
    if path.suffix not in (".parquet", ".csv"):
        raise InputError(f"{str(path)!r}: a sweep table is a .parquet or .csv file")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a table is an ordinary file
        with os.fdopen(fd, "wb") as f:
            if path.suffix == ".parquet":
                df.to_parquet(f, engine="pyarrow", index=False)
            else:
                df.to_csv(f, index=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read a table written by :func:`write_table`.

    Raises:
        InputError: the file is not a readable sweep table.
    """
    import pandas as pd

    path = Path(path)
    try:
        if path.suffix == ".parquet":
            df = pd.read_parquet(path, engine="pyarrow")
        else:
            df = pd.read_csv(path, dtype={"task_id": str, "error": str})
    except Exception as e:
        raise InputError(f"{str(path)!r} is not a readable sweep table: {e}") from None
    for col in ("task_id", "task_index", "run_index", "error"):
        if col not in df.columns:
            raise InputError(f"{str(path)!r} is not a sweep table: it has no {col!r} column")
    df["error"] = df["error"].fillna("").astype(str)
    return df
