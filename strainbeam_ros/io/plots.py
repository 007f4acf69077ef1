"""The paper's kinds of figure from a recorded run, as PNG files (matplotlib, no ROS).

    tip_displacement.png   tip displacement history (Su & Cesnik Figs. 4, 18, 21)
    deformed_profiles.png  beam shapes at several times (Figs. 5, 9)
    phase_plane.png        tip vertical velocity vs displacement (Figs. 19, 22)
    tip_fft.png            amplitude spectrum of the vertical tip displacement (Figs. 20, 23)
    modes.png              normal mode shapes of the case (Appendix, Figs. A1-A10); needs the case

Axes are the bag's REP-103 world axes (x forward, y left, z up); "vertical" is z.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import beam_run as br

KINDS = ("tip_displacement", "deformed_profiles", "phase_plane", "tip_fft", "modes")
DPI = 100


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    return plt


@dataclass
class PlotResult:
    files: dict[str, Path] = field(default_factory=dict)  # kind -> PNG
    skipped: dict[str, str] = field(default_factory=dict)  # kind -> why not
    peak_hz: float | None = None  # the FFT's peak frequency
    fft_window: tuple[float, float] | None = None  # s, the part of the run the FFT used


def span_of(run: br.BeamRun) -> float:
    s = br.node_arclength(run)
    return float(s.max()) if s.size and s.max() > 0 else 1.0


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def plot_tip_displacement(run: br.BeamRun, path: Path) -> Path:
    plt = _pyplot()
    d, ref = br.tip_displacement(run)
    span = span_of(run)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.2), sharex=True, height_ratios=[2, 1], layout="constrained")
    ax1.plot(run.t, d[:, 2], color="C0", lw=1.2)
    ax1.set_ylabel("vertical (z) [m]")
    ax1.secondary_yaxis("right", functions=(lambda x: 100 * x / span, lambda p: p * span / 100)).set_ylabel(
        "% of span")
    ax1.grid(alpha=0.3)
    ax2.plot(run.t, d[:, 0], color="C3", lw=1.0, label="x (forward)")
    ax2.plot(run.t, d[:, 1], color="C2", lw=1.0, label="y (left)")
    ax2.set_ylabel("in-plane [m]")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="best", fontsize=8)
    ax2.grid(alpha=0.3)
    fig.suptitle(f"Tip displacement history (paper Figs. 4, 18, 21) — from the {ref} tip, span {span:g} m",
                 fontsize=10)
    return _save(fig, path)


def profile_times(t: np.ndarray, count: int = 8, start: float | None = None) -> np.ndarray:
    """Indices of `count` samples spread evenly over the run from t = start (default: its first sample),
    the last sample included."""
    first = 0 if start is None else int(min(np.searchsorted(t, start - 1e-12), len(t) - 1))
    return np.unique(np.round(np.linspace(first, len(t) - 1, min(count, len(t) - first))).astype(int))


def span_axis(run: br.BeamRun) -> np.ndarray:
    """Unit horizontal vector from the root to the tip of the first sample (the beam's span direction)."""
    off = run.member_offsets[run.case.tip_member if run.case is not None else 0]
    v = run.positions[0, run.tip_node] - run.positions[0, off]
    v[2] = 0.0
    if np.linalg.norm(v) < 1e-9:
        v = br.section_axes(run.quats[0, off])[0].copy()
        v[2] = 0.0
    n = np.linalg.norm(v)
    return v / n if n > 0 else np.array([0.0, -1.0, 0.0])


def plot_profiles(run: br.BeamRun, path: Path, count: int = 8, start: float | None = None) -> Path:
    plt = _pyplot()
    u = span_axis(run)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    idx = profile_times(run.t, count, start)
    cmap = plt.get_cmap("viridis")
    for j, k in enumerate(idx):
        c = cmap(j / max(len(idx) - 1, 1))
        for off, n in zip(run.member_offsets, run.member_node_counts):
            p = run.positions[k, off:off + n]
            ax.plot(p @ u, p[:, 2], "-", color=c, lw=1.3, marker="o", ms=2,
                    label=f"t = {run.t[k]:.3g} s" if off == 0 else None)
    ax.set_xlabel(f"spanwise position along ({u[0]:.2g}, {u[1]:.2g}, 0) [m]")
    ax.set_ylabel("vertical position z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best", ncol=2)
    ax.set_title("Deformed profiles: beam shapes at several times (paper Figs. 5, 9)", fontsize=10)
    return _save(fig, path)


def plot_phase_plane(run: br.BeamRun, path: Path) -> Path:
    plt = _pyplot()
    d, ref = br.tip_displacement(run)
    v = br.tip_velocity(run)
    fig, ax = plt.subplots(figsize=(6.4, 5), layout="constrained")
    pts = ax.scatter(d[:, 2], v[:, 2], c=run.t, s=2, cmap="viridis", lw=0)
    ax.plot(d[:, 2], v[:, 2], color="0.6", lw=0.4, zorder=0)
    ax.plot(d[0, 2], v[0, 2], "o", color="C3", ms=5, label=f"start (t = {run.t[0]:g} s)")
    fig.colorbar(pts, ax=ax, label="time [s]")
    ax.set_xlabel(f"tip vertical displacement (from the {ref} tip) [m]")
    ax.set_ylabel("tip vertical velocity [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("Phase plane of the tip motion (paper Figs. 19, 22)", fontsize=10)
    return _save(fig, path)


def tip_spectrum(t: np.ndarray, z: np.ndarray, start: float | None = None, pad: int = 16):
    """(frequencies Hz, amplitude m, peak Hz, window) of z(t) for t >= start (default: the second half of
    the run, where an LCO is settled): mean removed, Hann window, amplitude-corrected, zero padded."""
    t = np.asarray(t, float)
    if start is None:
        start = t[0] + 0.5 * (t[-1] - t[0])
    sel = t >= start - 1e-12
    x = np.asarray(z, float)[sel]
    if x.size < 4:
        raise br.RunError(f"the FFT needs at least 4 samples after t = {start:g} s, the run has {x.size}")
    dt = float(np.median(np.diff(t[sel])))
    x = x - x.mean()
    w = np.hanning(x.size)
    n = pad * x.size
    X = np.abs(np.fft.rfft(x * w, n)) * 2.0 / w.sum()  # a sine of amplitude A peaks at A
    f = np.fft.rfftfreq(n, dt)
    k = int(np.argmax(X[1:]) + 1) if X.size > 1 else 0
    return f, X, float(f[k]), (float(t[sel][0]), float(t[sel][-1]))


def plot_fft(run: br.BeamRun, path: Path, start: float | None = None) -> tuple[Path, float, tuple]:
    plt = _pyplot()
    d, _ = br.tip_displacement(run)
    f, X, peak, win = tip_spectrum(run.t, d[:, 2], start)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    ax.plot(f, X, color="C0", lw=1.2)
    ax.axvline(peak, color="C3", lw=0.8, ls="--")
    ax.annotate(f"peak {peak:.4g} Hz", (peak, X.max()), xytext=(8, -12), textcoords="offset points", color="C3")
    ax.set_xlim(0, min(f[-1], max(5 * peak, 1.0)) if peak > 0 else f[-1])
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude of the vertical tip displacement [m]")
    ax.grid(alpha=0.3)
    ax.set_title(f"FFT of the tip response, t = {win[0]:.3g}–{win[1]:.3g} s (paper Figs. 20, 23)", fontsize=10)
    return _save(fig, path), peak, win


def mode_shapes(case, count: int = 10, about: str = "deformed", fraction: float = 0.12):
    """[(frequency Hz, label, reference nodes (N, 3), moded nodes (N, 3), reference half chord (N, 3), moded
    half chord)] in REP-103 axes.  A mode is the linear change of the shape along its strain vector,
    scaled so that its largest displacement (chord ends included) is `fraction` of the span."""
    from ..core import solvers
    from ..core import structure as stc
    from ..core.model import ModalSettings

    system = solvers.build_system(case, settings=ModalSettings())[0]  # full FEM, with the case's aero
    asm = system.asm
    modes = solvers.modes_of(case, asm, about=about, count=count)
    eps_ref = asm.eps0
    if about == "deformed":  # the same static (aeroelastic) solution modes_of linearizes about
        eps_ref = solvers.static(system, case.static).eps
    R = br._R_ROS_PAPER
    span = max(m.length for m in case.structure.members)
    half = 0.5 * (case.aero.chord if case.aero is not None else 0.1 * span)

    def shape(eps):
        k = stc.kinematics(asm, eps)
        return k.p @ R.T, half * (k.G[:, 0:3, 1] @ R.T)  # positions, half chord along w_y

    p0, c0 = shape(eps_ref)
    out = []
    h = 1e-6
    for j in range(len(modes.frequencies_hz)):
        # central differences: the mode's displacement per unit modal amplitude
        pp, cp = shape(eps_ref + h * modes.shapes[:, j])
        pm, cm = shape(eps_ref - h * modes.shapes[:, j])
        dp, dc = (pp - pm) / (2 * h), (cp - cm) / (2 * h)
        move = max(np.abs(dp).max(), np.abs(dp + dc).max(), np.abs(dp - dc).max(), 1e-300)
        a = fraction * span / move
        out.append((float(modes.frequencies_hz[j]), modes.labels[j], p0, p0 + a * dp, c0, c0 + a * dc))
    return out


def plot_modes(case, path: Path, count: int = 10, about: str = "deformed") -> Path:
    plt = _pyplot()
    shapes = mode_shapes(case, count, about)
    cols = min(5, len(shapes))
    rows = int(np.ceil(len(shapes) / cols))
    allp = np.vstack([np.vstack([p0 + c0, p0 - c0, p1 + c1, p1 - c1]) for _, _, p0, p1, c0, c1 in shapes])
    lo, hi = allp.min(0), allp.max(0)
    pad = 0.03 * (hi - lo).max()
    lo, hi = lo - pad, hi + pad
    fig = plt.figure(figsize=(2.7 * cols, 2.4 * rows + 0.4), layout="constrained")
    for j, (f, label, p0, p1, c0, c1) in enumerate(shapes):
        ax = fig.add_subplot(rows, cols, j + 1, projection="3d")
        for p, c, col, lw in ((p0, c0, "0.6", 0.8), (p1, c1, "C0", 1.4)):
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=col, lw=lw)
            # chord lines (leading to trailing edge) at every element end show the twist
            for k in range(0, len(p), 2):
                ax.plot([p[k, 0] + c[k, 0], p[k, 0] - c[k, 0]], [p[k, 1] + c[k, 1], p[k, 1] - c[k, 1]],
                        [p[k, 2] + c[k, 2], p[k, 2] - c[k, 2]], color=col, lw=0.7 * lw)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 0.08 * (hi - lo).max())))  # equal scales
        ax.view_init(elev=20, azim=-30)
        ax.set_title(f"mode {j + 1}: {f:.3g} Hz ({label.replace('_', ' ')})", fontsize=8, pad=0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(plt.MaxNLocator(3))
            axis.pane.set_visible(False)
        ax.tick_params(labelsize=5, pad=-2)
        ax.set_xlabel("x [m]", fontsize=6, labelpad=-10)
        ax.set_ylabel("y [m]", fontsize=6, labelpad=-8)
        ax.set_zlabel("z [m]", fontsize=6, labelpad=-10)
    fig.suptitle(f"Normal modes of {case.name} about the {about} shape (paper Appendix, Figs. A1–A10); "
                 "grey: reference shape, blue: mode shape (scaled)", fontsize=9)
    return _save(fig, path)


def plot_all(run: br.BeamRun, out, kinds=KINDS, fft_start: float | None = None, mode_count: int = 10,
             about: str = "deformed", profile_start: float | None = None) -> PlotResult:
    """Every kind asked for into folder `out` as <kind>.png; modes only when the run's case is known."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res = PlotResult()
    for kind in kinds:
        path = out / f"{kind}.png"
        if kind == "tip_displacement":
            res.files[kind] = plot_tip_displacement(run, path)
        elif kind == "deformed_profiles":
            res.files[kind] = plot_profiles(run, path, start=profile_start)
        elif kind == "phase_plane":
            res.files[kind] = plot_phase_plane(run, path)
        elif kind == "tip_fft":
            res.files[kind], res.peak_hz, res.fft_window = plot_fft(run, path, fft_start)
        elif kind == "modes":
            if run.case is None:
                res.skipped[kind] = "no case: pass --case, or record the case name in the bag's custom data"
            else:
                res.files[kind] = plot_modes(run.case, path, mode_count, about)
        else:
            raise ValueError(f"unknown plot kind {kind!r} (known: {', '.join(KINDS)})")
    return res
