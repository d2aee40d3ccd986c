"""Figures of the load data (DESIGN section 11): the utilization bar chart and the load diagram.

Like :mod:`dlcc.plots`, every function builds a :class:`matplotlib.figure.Figure`
on an Agg canvas (no pyplot, nothing shown), saves it to ``path`` when one is
given (the format follows the extension) and returns it; the data drawn are
the inputs unchanged (%, kg, m), so a figure can be checked through its artists.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DPI = 120
OVER_COLOUR = "tab:red"
COLUMN_COLOURS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:purple",
    "tab:brown",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
    "tab:pink",
)
LEGEND_COLUMNS = 4  # legend entries per row above the bars


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure on an Agg canvas (matplotlib imported only when drawing)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | os.PathLike | None) -> Figure:
    """Save ``fig`` to ``path`` (when given) and return it."""
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


def utilization_path(path: str | os.PathLike) -> str:
    """Where ``dlcc solve --plot PATH`` writes the utilization bar chart: ``PATH`` with
    ``-utilization`` before its extension (``r.png`` -> ``r-utilization.png``)."""
    root, ext = os.path.splitext(os.fspath(path))
    return f"{root}-utilization{ext}"


def plot_utilization(table, path: str | os.PathLike | None = None) -> Figure:
    """Bar chart of a :class:`dlcc.utilization.Utilization`: per joint one bar per limit, %.

    Each joint has a group of bars (one per column, in the table's order and
    colours) whose heights are the largest shares along the motion in %; a
    bar past 100 % is red-edged and hatched, an infinite share is drawn at the
    top of the axes with its label ``inf``. A dashed line marks 100 %, the
    legend sits above the bars in rows of :data:`LEGEND_COLUMNS`, the
    title gives the payload and the verdict. Limits a joint does not have
    have no bar.
    """
    shares = 100.0 * np.asarray(table.shares, dtype=float)
    n, count = shares.shape
    finite = shares[np.isfinite(shares)]
    top = max(110.0, 1.08 * float(finite.max()) if finite.size else 110.0)
    fig = new_figure(max(6.0, 1.1 * n + 2.5), 4.2)
    ax = fig.add_subplot()
    width = 0.8 / count
    for c, column in enumerate(table.columns):
        x = np.arange(n) + (c - (count - 1) / 2) * width
        heights = np.where(np.isinf(shares[:, c]), top, shares[:, c])
        over = shares[:, c] > 100.0 * (1.0 + 1e-6)
        bars = ax.bar(
            x, np.nan_to_num(heights, nan=0.0), width, label=column.title, color=COLUMN_COLOURS[c % len(COLUMN_COLOURS)]
        )
        for bar, share, is_over, height in zip(bars, shares[:, c], over, heights):
            if np.isnan(share):
                bar.set_visible(False)
                continue
            if is_over:
                bar.set_edgecolor(OVER_COLOUR)
                bar.set_linewidth(1.5)
                bar.set_hatch("//")
            text = "inf" if np.isinf(share) else f"{share:.1f}" if 95.0 <= share <= 105.0 else f"{share:.0f}"
            ax.annotate(
                text,
                (bar.get_x() + bar.get_width() / 2, min(height, top)),
                ha="center",
                va="bottom",
                fontsize="x-small",
                xytext=(0, 1),
                textcoords="offset points",
            )
    ax.axhline(100.0, color="black", linestyle="--", linewidth=1.0)
    rows = -(-count // LEGEND_COLUMNS)
    ax.set_ylim(0.0, top * (1.06 + 0.09 * rows))
    ax.set_xticks(np.arange(n))
    ax.set_xticklabels(list(table.joints), rotation=20, ha="right", fontsize="small")
    ax.set_ylabel("largest share along the motion (%)")
    ax.legend(loc="upper left", fontsize="small", ncols=min(count, LEGEND_COLUMNS))
    verdict = "fits" if table.fits else "overloaded"
    ax.set_title(
        f"{table.problem}: utilization at {table.payload_kg:.4g} kg, {verdict}\n({table.motion})", fontsize="medium"
    )
    return save(fig, path)


def level_values(values: np.ndarray, count: int = 8) -> np.ndarray:
    """Round-numbered levels inside the range of the finite ``values`` (matplotlib's MaxNLocator)."""
    from matplotlib.ticker import MaxNLocator

    finite = values[np.isfinite(values)]
    low, high = float(finite.min()), float(finite.max())
    levels = MaxNLocator(nbins=count).tick_values(low, high)
    inside = levels[(levels > low) & (levels < high)]
    return inside if inside.size else np.array([0.5 * (low + high)])


def plot_load_diagram(diagram, path: str | os.PathLike | None = None) -> Figure:
    """The load diagram of a :class:`dlcc.load_diagram.LoadDiagram`, drawn as vendors draw theirs.

    ``L_xy`` (m) across, ``L_z`` (m) up, level lines of m* (kg) labelled with
    their mass over a light filled map of m*; every grid point is a dot
    coloured by what bound it (the legend below the axes), with its m* in
    small print (a red cross where it was not solved). The
    region between a line and the origin carries at least that line's mass
    (where m* falls with the offset). A grid of one row or one column
    is drawn as m* against the offset that varies.
    """
    lz, lxy = np.asarray(diagram.lz, dtype=float), np.asarray(diagram.lxy, dtype=float)
    payload = np.asarray(diagram.payload, dtype=float)
    fig = new_figure(6.4, 5.8)
    ax = fig.add_subplot()
    title = f"{diagram.problem}: load diagram ({diagram.method}), m* in kg"
    solved = np.isfinite(payload)
    if lz.size >= 2 and lxy.size >= 2 and int(solved.sum()) >= 3 and np.ptp(payload[solved]) > 0:
        order_z, order_xy = np.argsort(lz), np.argsort(lxy)
        grid = payload[np.ix_(order_z, order_xy)]
        x, y = lxy[order_xy], lz[order_z]
        masked = np.ma.masked_invalid(grid)
        levels = level_values(grid)
        bands = np.concatenate([[np.nanmin(grid)], levels, [np.nanmax(grid)]])
        ax.contourf(x, y, masked, levels=bands, cmap="Blues", alpha=0.45, antialiased=True)
        lines = ax.contour(x, y, masked, levels=levels, colors="black", linewidths=1.3)
        ax.clabel(lines, fmt=lambda m: f"{m:g} kg", fontsize="small", inline_spacing=4)
        xx, yy = np.meshgrid(x, y)
        binding = np.asarray(diagram.binding, dtype=object)[np.ix_(order_z, order_xy)]
        kinds = sorted({b for b in binding.ravel() if b is not None})
        for k, kind in enumerate(kinds):
            at = np.array([[b == kind for b in row] for row in binding])
            ax.plot(
                xx[at],
                yy[at],
                "o",
                markersize=4,
                color=COLUMN_COLOURS[k % len(COLUMN_COLOURS)],
                label=f"bound by the {kind}",
            )
        for xi, yi, m in zip(xx.ravel(), yy.ravel(), grid.ravel()):
            if np.isfinite(m):
                ax.annotate(
                    f"{m:.3g}", (xi, yi), xytext=(3, 3), textcoords="offset points", fontsize="xx-small", color="0.3"
                )
        if np.any(~np.isfinite(grid)):
            ax.plot(xx[~np.isfinite(grid)], yy[~np.isfinite(grid)], "x", color=OVER_COLOUR, label="not solved")
        ax.set_xlabel("L_xy: payload cog off the tip z axis, along tip x (m)")
        ax.set_ylabel("L_z: payload cog along the tip z axis (m)")
        pad_x, pad_y = 0.04 * np.ptp(x), 0.04 * np.ptp(y)
        ax.set_xlim(x.min() - pad_x, x.max() + pad_x)
        ax.set_ylim(y.min() - pad_y, y.max() + pad_y)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize="x-small", ncols=1, frameon=False)
    else:
        along_z = lz.size >= lxy.size
        offsets = lz if along_z else lxy
        values = payload[:, 0] if along_z else payload[0, :]
        order = np.argsort(offsets)
        ax.plot(offsets[order], values[order], "o-", color="black")
        ax.set_xlabel(
            "L_z: payload cog along the tip z axis (m)"
            if along_z
            else "L_xy: payload cog off the tip z axis, along tip x (m)"
        )
        ax.set_ylabel("m* (kg)")
        fixed = lxy[0] if along_z else lz[0]
        title += f", {'L_xy' if along_z else 'L_z'} = {fixed:g} m"
        if not np.any(np.isfinite(values)):
            ax.text(0.5, 0.5, "no point solved", ha="center", va="center", transform=ax.transAxes)
    ax.set_title(title, fontsize="medium")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    return save(fig, path)
