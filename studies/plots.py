"""The plots a study file asks for: each metric against its x axis."""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

from .metrics import unit_of
from .study_file import Study


def write_plots(study: Study, rows: list[dict], out: Path) -> list[Path]:
    """The study's plots: each metric against its x axis, one line per value of
    ``lines``; over the other axes the mean is drawn with the min–max band shaded."""
    if not study.plots:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    folder = out / "plots"
    folder.mkdir(exist_ok=True)
    written = []
    for spec in study.plots:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        groups = sorted({r["values"][spec.lines] for r in ok}, key=_order) if spec.lines else [None]
        for g in groups:
            sel = [r for r in ok if spec.lines is None or r["values"][spec.lines] == g]
            xs = sorted({r["values"][spec.x] for r in sel}, key=_order)
            ys = [
                [r["metrics"][spec.metric] for r in sel
                 if r["values"][spec.x] == x and spec.metric in r["metrics"]]
                for x in xs
            ]  # fmt: skip
            keep = [i for i, y in enumerate(ys) if y]
            if not keep:
                continue
            xv = [xs[i] for i in keep]
            mean = [float(np.mean(ys[i])) for i in keep]
            label = (
                f"{spec.lines} = {g:g}"
                if isinstance(g, (int, float))
                else (f"{spec.lines} = {g}" if spec.lines else spec.metric)
            )
            line = ax.plot(xv, mean, "o-", label=label)[0]
            if any(len(ys[i]) > 1 for i in keep):
                ax.fill_between(
                    xv, [min(ys[i]) for i in keep], [max(ys[i]) for i in keep],
                    color=line.get_color(), alpha=0.15, lw=0,
                )  # fmt: skip
        ax.set_xlabel(f"{spec.x} [{study.units(spec.x)}]")
        ax.set_ylabel(f"{spec.metric} [{unit_of(spec.metric)}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"study {study.name}", fontsize=10)
        fig.tight_layout()
        name = f"{spec.metric}_vs_{spec.x}" + (f"_per_{spec.lines}" if spec.lines else "")
        path = folder / f"{name}.png"
        tmp = folder / f".{name}.{uuid.uuid4().hex[:8]}.png"
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        os.replace(tmp, path)
        written.append(path)
    return written


def _order(v):
    return (0, v) if isinstance(v, (int, float)) else (1, str(v))
