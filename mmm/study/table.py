"""The sweep's tidy table: one row per task x simulation run, written atomically.

Columns: ``task_id``, ``task_index``, ``run_index``, the inputs (``arm``, ``override.<key>``,
``path.<key>``, ``plan.<key>``, ``strategy``, ``sim.<key>``), the metrics (SI units in the
names, :data:`~mmm.sweep.spec.METRICS`) and ``error`` (empty when the row succeeded, else one
line: the exception's type and message).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..files import atomic_save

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
    """Write ``df`` to ``path`` (``.parquet`` or ``.csv``) atomically
    (:func:`mmm.files.atomic_save`: a reader never sees a partial file; of two concurrent
    writers one complete file remains).

    Raises:
        InputError: another extension.
        OutputError: the file cannot be written (the previous table is unchanged).
    """
    path = Path(path)
    if path.suffix not in (".parquet", ".csv"):
        raise InputError(f"{str(path)!r}: a sweep table is a .parquet or .csv file")
    if path.suffix == ".parquet":
        atomic_save(path, lambda fh: df.to_parquet(fh, engine="pyarrow", index=False))
    else:
        atomic_save(path, lambda fh: df.to_csv(fh, index=False))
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
