"""Pictures of a sweep (OUT/results.parquet of `strainbeam sweep`), as PNG files (matplotlib, no ROS).

    flutter_vs_<key>.png   flutter speed and frequency over one parameter (flutter sweeps)
    flutter_map.png        flutter speed and frequency over two parameters (flutter sweeps on a grid)
    exceedance.png         exceedance probability of the gust-load peaks (simulate sweeps with a random
                           parameter or a list of seeds, e.g. turbulence seeds): P(peak > x) = i / (n + 1)
                           for the i-th largest
    lco_vs_<key>.png       LCO amplitude (and frequency) over one parameter (simulate sweeps with lco outputs)
    figures_vs_<key>.png   the numeric figures over one parameter (modes, static and anything else)

Failed points are left out of the curves and counted in the titles.  Angles given in degrees in the
spec (`units: deg`) are drawn in degrees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DPI = 100
_FIXED = ("point", "hash", "kind", "status", "error", "wall_time_s", "cpu_time_s", "worker", "speeds")


class SweepPlotError(Exception):
    """Nothing to draw, or an unreadable sweep folder."""


@dataclass
class SweepPlots:
    files: dict[str, Path] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _axis(param: dict, rows: list[dict]):
    key = param["key"]
    x = np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])
    label = key
    if param.get("units") == "deg":
        x = np.degrees(x)
        label = f"{key} [deg]"
    return x, label


def _short(key: str) -> str:
    return key.split(".")[-1]


def _values(rows, col):
    return np.array([np.nan if (r.get(col) is None or r.get("status") != "ok") else float(r[col]) for r in rows])


def _failed(rows) -> str:
    n = sum(r.get("status") != "ok" for r in rows)
    return f" ({n} failed point{'s' if n != 1 else ''} left out)" if n else ""


def _numeric(rows, col) -> bool:
    vals = [r.get(col) for r in rows if r.get(col) is not None]
    return bool(vals) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def flutter_vs(rows, param, out: Path, title: str) -> Path:
    plt = _pyplot()
    x, xl = _axis(param, rows)
    o = np.argsort(x)
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for a, col, yl in ((ax[0], "flutter_speed", "flutter speed [m/s]"),
                       (ax[1], "flutter_frequency_hz", "flutter frequency [Hz]")):
        y = _values(rows, col)
        a.plot(x[o], y[o], "o-")
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
    ax[1].set_xlabel(xl)
    ax[0].set_title(title + _failed(rows))
    return _save(fig, out / f"flutter_vs_{_short(param['key'])}.png")


def _grid(rows, p1, p2, col):
    x, xl = _axis(p1, rows)
    y, yl = _axis(p2, rows)
    xs, ys = np.unique(x[np.isfinite(x)]), np.unique(y[np.isfinite(y)])
    z = np.full((len(ys), len(xs)), np.nan)
    v = _values(rows, col)
    for xi, yi, vi in zip(x, y, v):
        if np.isfinite(xi) and np.isfinite(yi):
            z[np.searchsorted(ys, yi), np.searchsorted(xs, xi)] = vi
    return xs, ys, z, xl, yl


def flutter_map(rows, p1, p2, out: Path, title: str) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for a, col, lab in ((ax[0], "flutter_speed", "flutter speed [m/s]"),
                        (ax[1], "flutter_frequency_hz", "flutter frequency [Hz]")):
        xs, ys, z, xl, yl = _grid(rows, p1, p2, col)
        m = a.pcolormesh(xs, ys, np.ma.masked_invalid(z), shading="nearest")
        fig.colorbar(m, ax=a, label=lab)
        a.set_xlabel(xl)
        a.set_ylabel(yl)
    fig.suptitle(title + _failed(rows))
    return _save(fig, out / "flutter_map.png")


def exceedance_curve(values) -> tuple[np.ndarray, np.ndarray]:
    """(peaks, largest first; their exceedance probabilities i / (n + 1)), the Weibull plotting position:
    of n records, the i-th largest peak is exceeded with probability i / (n + 1).  NaNs are left out."""
    v = np.asarray(values, float)
    v = np.sort(v[np.isfinite(v)])[::-1]
    return v, np.arange(1, len(v) + 1) / (len(v) + 1)


def exceedance(rows, cols, out: Path, title: str) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for col in cols:
        v, p = exceedance_curve(_values(rows, col))
        if not len(v):
            continue
        ax.semilogy(v, p, "o-", ms=3, label=f"{col} (n = {len(v)})")
    ax.set_xlabel("peak strain per record")
    ax.set_ylabel("probability of exceedance")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title + _failed(rows))
    return _save(fig, out / "exceedance.png")


def lco_vs(rows, param, out: Path, title: str) -> Path:
    plt = _pyplot()
    x, xl = _axis(param, rows)
    o = np.argsort(x)
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for a, col, yl in ((ax[0], "lco_amplitude", "LCO amplitude, vertical tip [m]"),
                       (ax[1], "lco_frequency_hz", "LCO frequency [Hz]")):
        a.plot(x[o], _values(rows, col)[o], "o-")
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
    ax[1].set_xlabel(xl)
    ax[0].set_title(title + _failed(rows))
    return _save(fig, out / f"lco_vs_{_short(param['key'])}.png")


def figures_vs(rows, param, out: Path, title: str, skip=()) -> Path | None:
    plt = _pyplot()
    pkeys = {param["key"]}
    cols = [c for c in dict.fromkeys(k for r in rows for k in r)
            if c not in _FIXED and c not in pkeys and c not in skip and _numeric(rows, c)]
    if not cols:
        return None
    cols = cols[:8]
    x, xl = _axis(param, rows)
    o = np.argsort(x)
    n = len(cols)
    fig, ax = plt.subplots(math.ceil(n / 2), 2 if n > 1 else 1, figsize=(10 if n > 1 else 6, 2.6 * math.ceil(n / 2)),
                           squeeze=False)
    for a, col in zip(ax.flat, cols):
        a.plot(x[o], _values(rows, col)[o], "o-")
        a.set_title(col, fontsize=9)
        a.set_xlabel(xl, fontsize=8)
        a.grid(True, alpha=0.3)
    for a in list(ax.flat)[n:]:
        a.set_visible(False)
    fig.suptitle(title + _failed(rows))
    return _save(fig, out / f"figures_vs_{_short(param['key'])}.png")


def plot_sweep(rows: list[dict], meta: dict, out) -> SweepPlots:
    """The pictures that fit the sweep's kind and parameters, into folder `out`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res = SweepPlots()
    if not rows:
        raise SweepPlotError("the sweep has no finished points yet")
    kind = meta.get("kind")
    params = meta.get("parameters") or []
    # records: drawn values, or seeds given as a list (a turbulence seed is no axis to draw against)
    rand = [p for p in params if p.get("random") or p["key"].split(".")[-1] == "seed"]
    grid = [p for p in params if p not in rand]
    title = f"{meta.get('name', 'sweep')}: {kind}, {len(rows)} points"
    if kind == "flutter":
        if len(grid) == 1:
            res.files["flutter_vs"] = flutter_vs(rows, grid[0], out, title)
        elif len(grid) == 2:
            res.files["flutter_map"] = flutter_map(rows, grid[0], grid[1], out, title)
        else:
            res.skipped["flutter"] = f"needs one or two grid parameters, the sweep has {len(grid)}"
    peaks = [c for c in dict.fromkeys(k for r in rows for k in r) if c.endswith("_strain_peak")]
    if kind == "simulate":
        if peaks and (rand or not grid):
            res.files["exceedance"] = exceedance(rows, peaks, out, title)
        if any(r.get("lco_amplitude") is not None for r in rows) and len(grid) == 1:
            res.files["lco_vs"] = lco_vs(rows, grid[0], out, title)
    if kind in ("modes", "static") or (kind == "simulate" and "lco_vs" not in res.files and len(grid) == 1):
        if len(grid) == 1:
            f = figures_vs(rows, grid[0], out, title)
            if f is not None:
                res.files["figures_vs"] = f
        else:
            res.skipped["figures_vs"] = f"needs one grid parameter, the sweep has {len(grid)}"
    if not res.files and not res.skipped:
        res.skipped[kind or "sweep"] = "no picture fits this sweep's kind and parameters"
    return res
