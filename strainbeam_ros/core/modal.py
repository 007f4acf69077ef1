"""Linear normal modes in strain and their selection (paper Eq. 18-20, 22).

Cantilever: K_FF Phi = omega^2 M_FF(eps_ref) Phi.  Free-free: the full
[M_FF M_FB; M_BF M_BB] against blkdiag(K_FF, 0) gives six zero eigenvalues
(rigid-body modes, dropped from the list and reported apart) and coupled modes whose elastic part Phi_F is the
strain mode shape (Eq. 19-20).  Modes about a deformed state use M(eps_ref)
with the same constant K (paper II.G).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .model import STRAIN_NAMES, ModalSettings
from . import structure as stc


@dataclass(frozen=True)
class Modes:
    frequencies_hz: np.ndarray  # (k,)
    shapes: np.ndarray  # (n_eps, k) strain mode shapes Phi (elastic part)
    labels: tuple[str, ...]
    energy_fractions: np.ndarray  # (k, 4) strain energy share of each strain component
    symmetry: tuple[str, ...]  # symmetric | antisymmetric | none (mirrored members only)
    # free structure: the six rigid-body roots the elastic modes follow, sign(lambda) sqrt|lambda| / 2 pi
    # (zero to round-off: K annihilates rigid motion); empty when clamped
    rigid_body_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))


def mass_matrix(asm: stc.Assembly, eps: np.ndarray) -> np.ndarray:
    k = stc.kinematics(asm, eps)
    J = k.dense_J_h()
    if asm.free:
        J = np.hstack([J, stc.body_jacobian(k)])
    M = J.T @ (asm.M_h @ J)
    return 0.5 * (M + M.T)


def _symmetry(asm: stc.Assembly, phi: np.ndarray) -> str:
    sl = asm.eps_slices
    if len(sl) != 2 or (sl[0].stop - sl[0].start) != (sl[1].stop - sl[1].start):
        return "none"
    a, b = phi[sl[0]], phi[sl[1]]
    na = np.linalg.norm(a) + np.linalg.norm(b)
    if na == 0:
        return "none"
    # mirrored members: twist and edge bending change sign under the mirror, extension and flat bending do not
    sign = np.tile([1.0, -1.0, 1.0, -1.0], len(a) // 4)
    if np.linalg.norm(a - sign * b) < 1e-6 * na:
        return "symmetric"
    if np.linalg.norm(a + sign * b) < 1e-6 * na:
        return "antisymmetric"
    return "none"


def normal_modes(asm: stc.Assembly, eps_ref: np.ndarray | None = None, count: int | None = None) -> Modes:
    eps_ref = asm.eps0 if eps_ref is None else eps_ref
    M = mass_matrix(asm, eps_ref)
    n = asm.n_eps
    K = asm.K
    if asm.free:
        Kf = np.zeros_like(M)
        Kf[:n, :n] = K
        K = Kf
    lam, V = sla.eigh(K, M)
    rigid = np.zeros(0)
    if asm.free:
        order = np.argsort(lam)
        rigid = np.sign(lam[order][:6]) * np.sqrt(np.abs(lam[order][:6])) / (2 * np.pi)
        lam, V = lam[order][6:], V[:, order][:, 6:]
    lam = np.clip(lam, 0.0, None)
    if count is not None:
        lam, V = lam[:count], V[:, :count]
    Phi = V[:n]
    # normalize each strain shape to unit max, positive dominant entry
    idx = np.argmax(np.abs(Phi), axis=0)
    Phi = Phi / Phi[idx, np.arange(Phi.shape[1])]
    comp = np.zeros((Phi.shape[1], 4))
    for c in range(4):
        sel = np.zeros(n)
        sel[c::4] = 1.0
        Pc = Phi * sel[:, None]
        comp[:, c] = np.sum(Pc * (asm.K @ Pc), axis=0)
    frac = comp / np.maximum(comp.sum(axis=1, keepdims=True), 1e-300)
    labels = tuple(STRAIN_NAMES[i] for i in np.argmax(frac, axis=1))
    sym = tuple(_symmetry(asm, Phi[:, k]) for k in range(Phi.shape[1]))
    return Modes(np.sqrt(lam) / (2 * np.pi), Phi, labels, frac, sym, rigid)


def select(modes: Modes, settings: ModalSettings, count: int | None = None) -> np.ndarray:
    """Indices (0-based) of the modes the case asks for, in ascending frequency."""
    if settings.indices:
        idx = [i - 1 for i in settings.indices]
        if count is not None:
            idx = idx[:count]
        return np.array(idx, dtype=int)
    keep = []
    for i, (lab, sym) in enumerate(zip(modes.labels, modes.symmetry)):
        if settings.kinds and lab not in settings.kinds:
            continue
        if settings.symmetry != "any" and sym != settings.symmetry:
            continue
        keep.append(i)
    n = count if count is not None else settings.count
    if n is not None:
        keep = keep[:n]
    return np.array(keep, dtype=int)
