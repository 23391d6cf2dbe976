"""Box plots of a sweep's main metrics: one PNG per arm and metric, one box per method."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from clikqp.app.plots import save_figure, slug
from clikqp.app.sweep.summary import Columns, Group

PLOTTED = (
    ("min_margin", "smallest margin to a limit (range fraction)", False),
    ("drift_deg_first", "first-period drift (deg)", True),
    ("drift_deg_last", "last-period drift (deg)", True),
    ("max_error_m", "max tracking error (m)", True),
    ("path_length_deg", "joint path length (deg)", False),
    ("max_step_deg", "max joint step (deg)", False),
    ("step_time_median_us", "median step time (us)", False),
)


def box_plots(columns: Columns, groups: list[Group], out: Path, fmt: str = "png") -> list[Path]:
    """Write one box plot per arm and metric of PLOTTED into `out`; return the paths."""
    ok = columns.text("status") == "ok"
    written = []
    for arm in dict.fromkeys(g.arm for g in groups):
        mine = [g for g in groups if g.arm == arm]
        for column, title, log in PLOTTED:
            values = columns.numbers(column)
            data = [values[g.mask & ok] for g in mine]
            data = [d[np.isfinite(d)] for d in data]
            if not any(d.size for d in data):
                continue
            labels = [f"{g.method} [{g.solver}]" for g in mine]
            fig, ax = plt.subplots(figsize=(0.7 * len(mine) + 2.5, 5.0))
            ax.boxplot(data, showfliers=True, flierprops={"markersize": 2})
            ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right",
                          fontsize=8)
            values = np.concatenate(data)
            positive = values[values > 0]
            if log and positive.size == values.size:
                ax.set_yscale("log")
            elif log and positive.size:  # zeros too (a closed path): linear near zero only
                ax.set_yscale("symlog", linthresh=float(np.percentile(positive, 5)))
            ax.set_ylabel(title)
            ax.set_title(f"{arm}: {title}, {max(d.size for d in data)} runs")
            written.append(save_figure(fig, out / f"{slug(arm, 'arm')}_{column}.{fmt}"))
    return written
