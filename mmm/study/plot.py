"""Figures of a sweep table: a metric against one parameter, and strategy boxplots."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..files import save_figure

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["plot_metric", "plot_strategies", "strategy_table"]

_SCALE = {"_m": (1e3, "mm"), "_rad": (1.0, "rad"), "_rad_s": (1.0, "rad/s"), "_s": (1.0, "s")}


def _scaled(metric: str) -> tuple[float, str]:
    for suffix, (k, unit) in sorted(_SCALE.items(), key=lambda kv: -len(kv[0])):
        if metric.endswith(suffix):
            return k, unit
    return 1.0, ""


def _column(df: pd.DataFrame, name: str) -> None:
    if name not in df.columns:
        raise InputError(f"the table has no column {name!r}; columns: {list(df.columns)}")


def plot_strategies(
    df: pd.DataFrame,
    metric: str = "tip_error_rms_m",
    filename: str | os.PathLike[str] | None = None,
    title: str | None = None,
    log: bool = True,
) -> Any:
    """Boxplots of ``metric`` per strategy (successful rows only); returns the figure.

    Args:
        df: a sweep table.
        metric: the metric column (m metrics are drawn in mm).
        filename: also save the figure there (png, pdf or svg).
        title: the figure's title (default: the metric and the row count).
        log: logarithmic metric axis.
    """
    import matplotlib.pyplot as plt

    _column(df, metric)
    ok = df[df["error"] == ""]
    strategies = [s for s in ("none", "fixed", "tip", "full") if s in set(ok["strategy"])]
    strategies += sorted(set(ok["strategy"]) - set(strategies))
    k, unit = _scaled(metric)
    data = [k * ok.loc[ok["strategy"] == s, metric].astype(float).to_numpy() for s in strategies]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.boxplot(data, showfliers=True)
    ax.set_xticks(np.arange(1, len(strategies) + 1), strategies)
    for i, d in enumerate(data):
        if len(d):
            ax.annotate(f"median {np.median(d):.3g}", (i + 1, np.median(d)), xytext=(18, 0),
                        textcoords="offset points", fontsize=8, va="center")  # fmt: skip
    if log:
        ax.set_yscale("log")
    ax.set_ylabel(f"{metric} ({unit})" if unit else metric)
    failed = int((df["error"] != "").sum())
    ax.set_title(title or f"{metric} per strategy: {len(ok)} runs ({failed} failed)", fontsize=10)
    ax.grid(True, which="both", axis="y", alpha=0.3)
    fig.tight_layout()
    if filename is not None:
        save_figure(fig, filename, dpi=120)
    return fig


def plot_metric(
    df: pd.DataFrame,
    x: str,
    metric: str = "tip_error_rms_m",
    by: str = "strategy",
    filename: str | os.PathLike[str] | None = None,
    log: bool = True,
) -> Any:
    """``metric`` (median and range over the other parameters) against parameter ``x``, one
    line per value of ``by``; returns the figure."""
    import matplotlib.pyplot as plt

    for c in (x, metric, by):
        _column(df, c)
    ok = df[df["error"] == ""]
    k, unit = _scaled(metric)
    fig, ax = plt.subplots(figsize=(7, 4))
    for value, part in ok.groupby(by, sort=True):
        g = part.groupby(x)[metric].agg(["median", "min", "max"]).sort_index()
        xs = g.index.to_numpy(dtype=float)
        ax.plot(xs, k * g["median"], marker="o", label=f"{by} = {value}")
        ax.fill_between(xs, k * g["min"], k * g["max"], alpha=0.15)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(f"{metric} ({unit})" if unit else metric)
    ax.set_title(f"{metric}: median (line) and range (band) over the other parameters",
                 fontsize=10)  # fmt: skip
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    if filename is not None:
        save_figure(fig, filename, dpi=120)
    return fig


def strategy_table(df: pd.DataFrame, metric: str = "tip_error_rms_m") -> str:
    """A Markdown table of ``metric`` per strategy: runs, failed, invalid, median, 90th
    percentile and max (m metrics in mm)."""
    _column(df, metric)
    k, unit = _scaled(metric)
    lines = [
        f"| strategy | runs | failed | invalid | median ({unit}) | 90 % ({unit}) | max ({unit}) |",
        "|---|---|---|---|---|---|---|",
    ]
    order = [s for s in ("none", "fixed", "tip", "full") if s in set(df["strategy"])]
    order += sorted(set(df["strategy"]) - set(order))
    for s in order:
        part = df[df["strategy"] == s]
        ok = part[part["error"] == ""]
        v = k * ok[metric].astype(float).to_numpy()
        invalid = int((~ok["valid"].astype(bool)).sum()) if "valid" in ok.columns else 0
        stats = (
            f"{np.median(v):.3g} | {np.percentile(v, 90):.3g} | {np.max(v):.3g}"
            if len(v)
            else "- | - | -"
        )
        lines.append(f"| `{s}` | {len(part)} | {len(part) - len(ok)} | {invalid} | {stats} |")
    return "\n".join(lines)
