"""Strains -> nodal frames h and their Jacobians (paper Eq. 4-6).

Each member is a chain of constant-strain elements rooted at a frame fixed in
the body frame B.  An element's strain eps_e = (eps_x, kappa_x, kappa_y, kappa_z)
(Eq. 2) is the twist per unit length xi = (kappa; 1 + eps_x, 0, 0), so frames
are products of exact SE(3) exponentials: no series truncation, no small-angle
step.  A station is any point (element e, distance sigma into it); the paper's
three equally spaced nodes per element are stations at sigma = 0, ds/2, ds.

Jacobians are carried as spatial twists (resolved in B): perturbing element j
moves every station downstream of it by the same twist Xi_j, so
    delta theta_k = omega(Xi_j) d eps_j,   delta p_k = (v(Xi_j) + omega(Xi_j) x p_k) d eps_j
which gives J_theta_eps and J_p_eps; the axis vectors of h move by
delta w = delta theta x w, which gives J_h_eps (Eq. 5-6).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .step.s1_kinematics import evaluate as stations

@dataclass(frozen=True)
class Chain:
    """Geometry of one member's chain: element length, station layout, root frame."""

    n_elements: int
    ds: float
    root: np.ndarray  # (4, 4) root frame in B
    station_element: np.ndarray  # (K,) element index of each station
    station_sigma: np.ndarray  # (K,) arc length into that element

    station_table: np.ndarray  # (K,) row of each station in the table [identity, halves, fulls, extras]
    extra_count: int
    gather: np.ndarray  # (K, n): 0 downstream of station k, 1 + j for upstream element j, 1 + n + k for its own

    @staticmethod
    def build(length: float, n_elements: int, root: np.ndarray, extra_s=()) -> "Chain":
        ds = length / n_elements
        elem, sig, table = [0], [0.0], [0]
        for e in range(n_elements):
            elem += [e, e]
            sig += [0.5 * ds, ds]
            table += [1 + e, 1 + n_elements + e]
        for i, s in enumerate(extra_s):
            e = min(int(np.floor(s / ds)), n_elements - 1)
            elem.append(e)
            sig.append(s - e * ds)
            table.append(1 + 2 * n_elements + i)
        elem = np.array(elem)
        cols = np.arange(n_elements)[None, :]
        own = 1 + n_elements + np.arange(len(elem))[:, None]
        gather = np.where(cols < elem[:, None], 1 + cols, np.where(cols == elem[:, None], own, 0))
        return Chain(n_elements, ds, np.asarray(root, float), elem, np.array(sig),
                     np.array(table), len(extra_s), gather)

    @property
    def n_nodes(self) -> int:
        return 2 * self.n_elements + 1

    @cached_property
    def arrays(self):
        """The chain as the compiled kinematics stage takes it (one member, elements 0..n-1)."""
        n = self.n_elements
        idx = np.arange(n, dtype=np.int64)
        return (np.full(n, self.ds), idx - 1, 2 * idx + 2, np.zeros(n, np.int64), self.root[None].copy(),
                np.asarray(self.station_element, np.int64), np.asarray(self.station_sigma, float))

    @property
    def n_stations(self) -> int:
        return len(self.station_element)


@dataclass(frozen=True)
class ChainState:
    """Kinematics of one chain at one strain state (all resolved in B).

    Jacobians are kept in factored form: a perturbation of element j moves every
    station downstream of it by the spatial twist Xi_full[j] per unit strain, and
    the element's own stations by Xi_own[k].  `dense()` expands them into the
    matrices J_h_eps, J_theta_eps, J_p_eps of Eq. 5-6.
    """

    chain: Chain
    G: np.ndarray  # (K, 4, 4) station frames: columns w_x, w_y, w_z, position
    Xi_full: np.ndarray  # (n, 6, 4) spatial twist of each element's strains at its end and beyond
    Xi_own: np.ndarray  # (K, 6, 4) spatial twist of the station's own element's strains at the station
    G_ddot: np.ndarray | None  # (K, 4, 4) d2G/dt2 at zero strain acceleration (J_dot eps_dot)
    V: np.ndarray | None  # (K, 6) spatial velocity twist of each station

    @property
    def p(self) -> np.ndarray:
        return self.G[:, 0:3, 3]

    @property
    def R(self) -> np.ndarray:
        return self.G[:, 0:3, 0:3]

    def twists(self, rate: np.ndarray, stations=slice(None)) -> np.ndarray:
        """Spatial twist (K, 6) of the stations for a strain rate (or acceleration) `rate` (4n,)."""
        n = self.chain.n_elements
        r = np.asarray(rate, float).reshape(n, 4)
        per = np.einsum("eic,ec->ei", self.Xi_full, r)
        prefix = np.concatenate([np.zeros((1, 6)), np.cumsum(per, axis=0)])  # sum over j < e
        se = self.chain.station_element[stations]
        return prefix[se] + np.einsum("kic,kc->ki", self.Xi_own[stations], r[se])

    def generalized(self, wrench: np.ndarray) -> np.ndarray:
        """Generalized strain forces (4n,) of node wrenches (moment; force) (Nn, 6) about B's origin:
        Q_j = Xi_full_j^T (wrenches at element j's end and beyond) + Xi_own^T (its mid node), i.e. J^T F."""
        n = self.chain.n_elements
        suffix = np.cumsum(wrench[::-1], axis=0)[::-1]  # sum over k' >= k
        Q = np.einsum("eic,ei->ec", self.Xi_full, suffix[2::2]) \
            + np.einsum("eic,ei->ec", self.Xi_own[1:2 * n:2], wrench[1:2 * n:2])
        return Q.reshape(-1)

    def dense(self, stations=slice(None)):
        """(J_h (K, 12, 4n), J_theta (K, 3, 4n), J_p (K, 3, 4n)) of the selected stations."""
        ch = self.chain
        n = ch.n_elements
        gather = ch.gather[stations]
        K = gather.shape[0]
        table = np.concatenate([np.zeros((1, 6, 4)), self.Xi_full, self.Xi_own])
        Xi_k = table[gather].transpose(0, 2, 1, 3).reshape(K, 6, 4 * n)
        J_theta = Xi_k[:, 0:3]
        J_h = h_rates(self.G[stations], Xi_k)
        return J_h, J_theta, J_h[:, 0:3]


def h_rates(G: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """Rates of h = (p, w_x, w_y, w_z) (Eq. 4) for spatial twists (omega; v) of the frames G:
    p_dot = v + omega x p, w_dot = omega x w.  twist (K, 6) -> (K, 12); (K, 6, N) -> (K, 12, N)."""
    cols = twist.ndim == 3
    tw = twist if cols else twist[:, :, None]
    U = np.concatenate([G[:, None, 0:3, 3], np.swapaxes(G[:, 0:3, 0:3], 1, 2)], axis=1)  # (K, 4, 3)
    wx, wy, wz = (tw[:, None, i] for i in range(3))  # (K, 1, N)
    ux, uy, uz = (U[:, :, i, None] for i in range(3))  # (K, 4, 1)
    out = np.stack([wy * uz - wz * uy, wz * ux - wx * uz, wx * uy - wy * ux], axis=2)  # (K, 4, 3, N)
    out[:, 0] += tw[:, 3:6]
    out = out.reshape(G.shape[0], 12, tw.shape[2])
    return out if cols else out[:, :, 0]


def h_wrench(G: np.ndarray, f_h: np.ndarray) -> np.ndarray:
    """Wrench (moment; force) about B's origin of forces f_h (K, 12) conjugate to h at frames G:
    f . delta h = delta theta . (p x f_p + sum_a w_a x f_a) + delta v . f_p (step.s1_kinematics.h_wrench)."""
    from .step.s1_kinematics import h_wrench as kernel
    out = np.empty((G.shape[0], 6))
    kernel(np.ascontiguousarray(G, float), np.ascontiguousarray(f_h, float).reshape(-1, 4, 3), out)
    return out


def evaluate(chain: Chain, eps: np.ndarray, eps_dot: np.ndarray | None = None) -> ChainState:
    """Frames, Jacobian twists and (if eps_dot is given) velocities and the J_dot*eps_dot term of every
    station of one chain, by the compiled stage step.s1_kinematics (the one implementation)."""
    G, XiF, XiO, V, Gdd = stations(*chain.arrays, eps, eps_dot)
    return ChainState(chain=chain, G=G, Xi_full=XiF, Xi_own=XiO, G_ddot=Gdd, V=V)


def h_vector(G: np.ndarray) -> np.ndarray:
    """Stations' h (Eq. 4) as (K, 12): position, w_x, w_y, w_z."""
    return np.concatenate([G[:, 0:3, 3], G[:, 0:3, 0], G[:, 0:3, 1], G[:, 0:3, 2]], axis=1)


def angular_rate(R: np.ndarray, axis_rates: np.ndarray) -> np.ndarray:
    """omega (K, 3) of rigidly rotating frames from their axis rates: omega = 1/2 sum_a w_a x w_a_dot
    (step.s3_aero.angular_rate per frame).  R (K, 3, 3) has columns w_x, w_y, w_z; axis_rates (K, 3, 3)
    rows are w_x_dot, w_y_dot, w_z_dot.  Applied to axis accelerations it gives omega_dot exactly."""
    from .step.s3_aero import angular_rates
    out = np.empty((R.shape[0], 3))
    angular_rates(np.ascontiguousarray(R, float), np.ascontiguousarray(axis_rates, float), out)
    return out


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (K, 3) arrays, without np.cross's axis handling (a hot path)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)
