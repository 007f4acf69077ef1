"""Generalized mass, damping, stiffness and forces of the strain-based beam (paper Eq. 8-12).

The mass is the paper's: a constant matrix M on the nodal h vectors (Eq. 4), built
by integrating the section's h-mass along each half element with h varying
linearly between the element's three nodes (paper II.B), plus the point masses
(payloads, pods, engines) lumped onto the nodes with the same interpolation
(`point_mass_segment`).  M_FF = J_he^T M J_he
and its partners (Eq. 11) then follow from the Jacobians.  The gyroscopic and
Coriolis terms of Eq. 9-11 (J_dot, H_hb) are not formed as matrices: the inertial
acceleration of every h component is computed directly,

    a_h = J_he eps_ddot + J_hb beta_dot + J_dot_he eps_dot + (frame-rate terms of B),

and the inertial generalized force is [J_he J_hb]^T M a_h, which is the same
virtual work (Eq. 8-9) term for term.  Gravity enters as a uniform acceleration
-g of every material point, so N g (Eq. 8) is M applied to g on the position rows.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from . import kinematics as kin
from .step.s1_kinematics import (evaluate as stations, generalized as generalized_k, h_of, h_rates as k1_h_rates,
                                 h_wrench as h_wrench_k, station_twists)
from .lie import rotation_matrix
from .rigid_body import quat_to_matrix
from .model import Case, DistributedLoad, PointLoad, PointMass, Structure


def _root_frame(member) -> np.ndarray:
    """The member's root frame: in B (root position, sweep/dihedral/pitch), or for a member hung from another
    the joint's constant offset in the parent's local frame w at the joint (position, quaternion x, y, z, w)."""
    G = np.eye(4)
    if member.parent < 0:
        G[0:3, 0:3] = rotation_matrix(member.sweep, member.dihedral, member.pitch)
    else:
        x, y, z, w = member.orientation
        G[0:3, 0:3] = quat_to_matrix(np.array([w, x, y, z], float))
    G[0:3, 3] = member.root_position
    return G


@dataclass(frozen=True)
class Assembly:
    """Everything about a case's structure that does not change with the state."""

    structure: Structure
    chains: tuple[kin.Chain, ...]
    eps_slices: tuple[slice, ...]
    node_offsets: tuple[int, ...]  # first global node index of each member
    n_nodes: int
    n_eps: int
    M_h: sp.csr_matrix  # (12 Nn, 12 Nn) constant mass on h, the point masses included
    W_lin: sp.csr_matrix  # (Nn, Nn) linear-interpolation load integration (B^F, B^M)
    K: np.ndarray  # (n_eps, n_eps)
    C: np.ndarray  # (n_eps, n_eps)
    eps0: np.ndarray  # (n_eps,)
    node_s: np.ndarray  # (Nn,) arc length of each node along its member
    node_member: np.ndarray  # (Nn,)
    point_loads: tuple[PointLoad, ...]
    distributed_loads: tuple[DistributedLoad, ...]
    station_of_load: tuple[tuple[int, int], ...]  # (member, station index in that chain)
    dist_weights: tuple[np.ndarray, ...]  # per distributed load: (Nn,) nodal indicator

    @property
    def free(self) -> bool:
        return self.structure.boundary == "free"

    @cached_property
    def layout(self):
        """The flat arrays the compiled stages take (step.s0_layout)."""
        from .step.s0_layout import build
        return build(self)

    @cached_property
    def station_gather(self) -> np.ndarray:
        """(K, E) index of each element's Jacobian twist at each station in [0, XiF, XiO] (0: the element is
        not upstream of the station; 1 + j: element j is a strict ancestor of the station's element in the
        tree, moving it by XiF_j; 1 + E + k: the station's own element, XiO_k): J of Eq. 5-6 in factored form."""
        L = self.layout
        E = L.el_ds.shape[0]
        up = np.zeros((E, E), bool)  # up[e, j]: j is a strict ancestor of e (parents come first: one pass)
        for e in range(E):
            p = L.el_parent[e]
            if p >= 0:
                up[e] = up[p]
                up[e, p] = True
        g = np.where(up[L.st_el], 1 + np.arange(E), 0)
        K = L.st_el.shape[0]
        g[np.arange(K), L.st_el] = 1 + E + np.arange(K)
        return g

    def undeformed_frames(self) -> np.ndarray:
        """(Nn, 4, 4) node frames in B at the initial strains eps^0 (the undeformed shape)."""
        return kinematics(self, self.eps0).G.copy()

    def tip_node(self, member: int = 0) -> int:
        return self.node_offsets[member] + self.chains[member].n_nodes - 1


def point_mass_segment(pm: PointMass, chain: kin.Chain, node_offset: int) -> tuple[int, int, float, float]:
    """(node a, node b, N_a, N_b): the two nodes around a point mass and h's linear weights there.

    The mass is distributed onto the nodes with the interpolation the paper's mass model already uses
    (Eq. 8: h linear between neighbouring nodes, h(s) = N_a h_a + N_b h_b), so its kinetic energy
    1/2 h_dot(s)^T (H (x) I3) h_dot(s) (PointMass.h_mass) is one more constant block
    [[N_a^2, N_a N_b], [N_a N_b, N_b^2]] (x) H (x) I3 of M_h.  It then moves with the nodal h exactly as the
    distributed mass does, and gravity, the inertial loads, the momenta and the modes all take it through
    the one mass assembly (M_h, step.s0_layout's segments, step.s2_loads.mass_apply).  A station of its
    own (as point loads have) would instead need the station's acceleration and J_dot outside h, i.e. a
    second inertial path with its own M_FF contribution (Eq. 11).  At a node (a tip, a root, any s on the
    node grid, the usual place of a payload) the weights are (1, 0) and the lumping is exact."""
    half = 0.5 * chain.ds
    x = min(max(pm.s / half, 0.0), chain.n_nodes - 1.0)
    a = min(int(np.floor(x)), chain.n_nodes - 2)
    nb = x - a
    if nb < 1e-12:
        nb = 0.0
    elif nb > 1.0 - 1e-12:
        nb = 1.0
    return node_offset + a, node_offset + a + 1, 1.0 - nb, nb


def assemble(case: Case) -> Assembly:
    st = case.structure
    chains, slices, offsets = [], [], []
    extra = {i: [] for i in range(len(st.members))}
    station_of_load = []
    for pl in case.point_loads:
        extra[pl.member].append(pl.s)
    e0 = n0 = 0
    M_blocks_rows, M_blocks_cols, M_blocks_vals = [], [], []
    W_rows, W_cols, W_vals = [], [], []
    K = np.zeros((st.n_strains, st.n_strains))
    eps0 = np.zeros(st.n_strains)
    node_s, node_member = [], []
    lin = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    I3 = np.eye(3)
    for i, mem in enumerate(st.members):
        ch = kin.Chain.build(mem.length, mem.elements, _root_frame(mem), extra[i])
        chains.append(ch)
        n4 = 4 * mem.elements
        slices.append(slice(e0, e0 + n4))
        offsets.append(n0)
        Kel = np.asarray(mem.section.stiffness, float) * ch.ds  # Eq. 8: int d_eps^T K eps ds
        for e in range(mem.elements):
            a = e0 + 4 * e
            K[a:a + 4, a:a + 4] = Kel
            eps0[a:a + 4] = mem.initial_strain
        Mh12 = np.kron(mem.section.h_mass(), I3)  # (12, 12)
        half = 0.5 * ch.ds
        for seg in range(2 * mem.elements):
            na, nb = n0 + seg, n0 + seg + 1
            for ia, gi in enumerate((na, nb)):
                for ib, gj in enumerate((na, nb)):
                    w = half * lin[ia, ib]
                    r, c = np.nonzero(Mh12)
                    M_blocks_rows.append(12 * gi + r)
                    M_blocks_cols.append(12 * gj + c)
                    M_blocks_vals.append(w * Mh12[r, c])
                    W_rows.append(gi)
                    W_cols.append(gj)
                    W_vals.append(w)
        node_s.extend(np.arange(ch.n_nodes) * half)
        node_member.extend([i] * ch.n_nodes)
        e0 += n4
        n0 += ch.n_nodes
    for pm in st.point_masses:
        na, nb, Na, Nb = point_mass_segment(pm, chains[pm.member], offsets[pm.member])
        H12 = np.kron(pm.h_mass(), I3)
        r, c = np.nonzero(H12)
        for gi, wi in ((na, Na), (nb, Nb)):
            for gj, wj in ((na, Na), (nb, Nb)):
                if wi * wj != 0.0:
                    M_blocks_rows.append(12 * gi + r)
                    M_blocks_cols.append(12 * gj + c)
                    M_blocks_vals.append(wi * wj * H12[r, c])
    counts = {i: 0 for i in extra}
    for pl in case.point_loads:
        station_of_load.append((pl.member, chains[pl.member].n_nodes + counts[pl.member]))
        counts[pl.member] += 1
    Nn = n0
    M_h = sp.csr_matrix(
        (np.concatenate(M_blocks_vals), (np.concatenate(M_blocks_rows), np.concatenate(M_blocks_cols))),
        shape=(12 * Nn, 12 * Nn),
    )
    W_lin = sp.csr_matrix((W_vals, (W_rows, W_cols)), shape=(Nn, Nn))
    node_s = np.asarray(node_s)
    node_member = np.asarray(node_member)
    dist_w = []
    for dl in case.distributed_loads:
        on = (node_member == dl.member) & (node_s >= dl.s_start - 1e-12) & (node_s <= dl.s_end + 1e-12)
        dist_w.append(on.astype(float))
    return Assembly(
        structure=st, chains=tuple(chains), eps_slices=tuple(slices), node_offsets=tuple(offsets),
        n_nodes=Nn, n_eps=st.n_strains, M_h=M_h, W_lin=W_lin, K=K, C=st.damping * K, eps0=eps0,
        node_s=node_s, node_member=node_member, point_loads=tuple(case.point_loads),
        distributed_loads=tuple(case.distributed_loads), station_of_load=tuple(station_of_load),
        dist_weights=tuple(dist_w),
    )


@dataclass(frozen=True)
class Kinematics:
    """Whole-structure kinematics at one state: nodes stacked over members, resolved in B.
    Stations are the nodes, then one per point load (step.s0_layout); XiF/XiO are the Jacobian
    twists of step.s1_kinematics, from which every J^T and J product below is taken."""

    asm: Assembly
    G_st: np.ndarray  # (K, 4, 4) all stations
    XiF: np.ndarray  # (E, 6, 4)
    XiO: np.ndarray  # (K, 6, 4)
    h_ddot_rel: np.ndarray | None  # (12 Nn,) J_dot_he eps_dot
    h_dot_rel: np.ndarray | None  # (12 Nn,) J_he eps_dot
    V: np.ndarray | None = None  # (K, 6) station velocity twists
    G_ddot_st: np.ndarray | None = None  # (K, 4, 4)

    @property
    def G(self) -> np.ndarray:
        return self.G_st[:self.asm.n_nodes]

    @property
    def p(self) -> np.ndarray:
        return self.G[:, 0:3, 3]

    @property
    def h(self) -> np.ndarray:
        return kin.h_vector(self.G).reshape(-1)

    def dense_twists(self, stations=slice(None)) -> np.ndarray:
        """(K, 6, n_eps) spatial twist of the selected stations per unit strain of every element (J_theta on
        rows 0:3): the ancestors' XiF and the own element's XiO over the tree (Assembly.station_gather)."""
        E = self.XiF.shape[0]
        table = np.concatenate([np.zeros((1, 6, 4)), self.XiF, self.XiO])
        Xi = table[self.asm.station_gather[stations]]  # (K, E, 6, 4)
        return Xi.transpose(0, 2, 1, 3).reshape(Xi.shape[0], 6, 4 * E)

    @property
    def stations(self) -> tuple:
        """Per point load: (G (4,4), J_p (3, n_eps), J_theta (3, n_eps))."""
        Nn = self.asm.n_nodes
        n = len(self.asm.point_loads)
        if n == 0:
            return ()
        sel = slice(Nn, Nn + n)
        Xi = self.dense_twists(sel)
        J_h = kin.h_rates(self.G_st[sel], Xi)
        return tuple((self.G_st[Nn + i], J_h[i, 0:3], Xi[i, 0:3]) for i in range(n))

    def h_rates(self, eps_rate: np.ndarray, body_twist: np.ndarray | None = None) -> np.ndarray:
        """J_he eps_rate (+ J_hb body_twist, body_twist = (v; omega)) as (12 Nn,), without forming J."""
        L = self.asm.layout
        tw = np.empty((self.G_st.shape[0], 6))
        station_twists(L.el_parent, L.el_end, L.st_el, self.XiF, self.XiO,
                       np.ascontiguousarray(eps_rate, float).reshape(-1, 4), tw)
        Nn = self.asm.n_nodes
        tw = tw[:Nn]
        if body_twist is not None:
            tw = tw + np.concatenate([body_twist[3:6], body_twist[0:3]])
        out = np.empty((Nn, 4, 3))
        k1_h_rates(self.G, np.ascontiguousarray(tw), out)
        return out.reshape(-1)

    def generalized(self, f_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J_he^T f_h, J_hb^T f_h) for forces f_h (12 Nn,) conjugate to h: suffix sums of wrenches."""
        Nn = self.asm.n_nodes
        w = np.empty((Nn, 6))
        h_wrench_k(self.G, np.ascontiguousarray(f_h, float).reshape(Nn, 4, 3), w)
        return self.wrench_generalized(w)

    def wrench_generalized(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J^T, resultant (force; moment)) of node wrenches w (Nn, 6) (moment; force) about B's origin."""
        L = self.asm.layout
        Q = np.empty((self.XiF.shape[0], 4))
        generalized_k(L.el_parent, L.el_member, L.root_node, L.el_mid, L.el_end, self.XiF, self.XiO, np.ascontiguousarray(w), Q)
        tot = w.sum(axis=0)
        return Q.reshape(-1), np.concatenate([tot[3:6], tot[0:3]])

    def dense_J_h(self) -> np.ndarray:
        """J_he (12 Nn, n_eps) (Eq. 6)."""
        Nn = self.asm.n_nodes
        return kin.h_rates(self.G, self.dense_twists(slice(0, Nn))).reshape(12 * Nn, self.asm.n_eps)

    def dense_J_p_theta(self) -> tuple[np.ndarray, np.ndarray]:
        """(J_pe, J_theta_e) as (Nn, 3, n_eps) each."""
        Xi = self.dense_twists(slice(0, self.asm.n_nodes))
        return kin.h_rates(self.G, Xi)[:, 0:3], Xi[:, 0:3]


def kinematics(asm: Assembly, eps: np.ndarray, eps_dot: np.ndarray | None = None) -> Kinematics:
    """Kinematics of every station at a strain state (and rate), by the compiled stage s1."""
    L = asm.layout
    Nn = asm.n_nodes
    G, XiF, XiO, V, Gdd = stations(L.el_ds, L.el_parent, L.el_end, L.el_member, L.roots, L.st_el, L.st_sigma,
                                   eps, eps_dot)
    hd = hdd = None
    if eps_dot is not None:
        hd = np.empty((Nn, 4, 3))
        k1_h_rates(G[:Nn], V[:Nn], hd)
        hd = hd.reshape(-1)
        hdd = _h_of(Gdd[:Nn])
    return Kinematics(asm=asm, G_st=G, XiF=XiF, XiO=XiO, h_ddot_rel=hdd, h_dot_rel=hd, V=V, G_ddot_st=Gdd)


def kinematics_of(asm: Assembly, W, dynamic: bool) -> Kinematics:
    """The Kinematics held in a compiled-step workspace (step.s4_residual.Work); shares its arrays."""
    return Kinematics(asm=asm, G_st=W.G, XiF=W.XiF, XiO=W.XiO,
                      h_ddot_rel=W.acc0.reshape(-1) if dynamic and not asm.free else (
                          _h_of(W.Gdd[:asm.n_nodes]) if dynamic else None),
                      h_dot_rel=W.hd.reshape(-1) if dynamic else None,
                      V=W.V if dynamic else None, G_ddot_st=W.Gdd if dynamic else None)


def _h_of(G: np.ndarray) -> np.ndarray:
    out = np.empty((G.shape[0], 4, 3))
    h_of(np.ascontiguousarray(G), out)
    return out.reshape(-1)


def body_jacobian(k: Kinematics) -> np.ndarray:
    """J_hb (12 Nn, 6): rigid motion (delta p_B, delta theta_B) of B moves h as
    delta p = delta p_B + delta theta_B x p, delta w = delta theta_B x w."""
    eye = np.eye(6)
    tw = np.concatenate([eye[3:6], eye[0:3]])  # rows (omega; v) of the unit body twists (v; omega)
    return kin.h_rates(k.G, np.broadcast_to(tw, (k.G.shape[0], 6, 6))).reshape(-1, 6)


def node_loads_generalized(k: Kinematics, F: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces (J_pe^T F + J_theta_e^T M, and the resultant (force; moment) about B's
    origin) of nodal forces F and moments M (Nn, 3), resolved in B: one wrench (M + p x F; F) per node."""
    p = k.p
    w = np.empty((F.shape[0], 6))
    w[:, 0:3] = M + kin.cross(p, F)
    w[:, 3:6] = F
    return k.wrench_generalized(w)


@dataclass(frozen=True)
class AppliedLoad:
    """A load commanded at run time (e.g. from the loads/external topic) at arc length s of a member.
    Dead: force/moment in G; follower: in the local frame w at s (rotates with the beam)."""
    member: int
    s: float
    force: tuple = (0.0, 0.0, 0.0)
    moment: tuple = (0.0, 0.0, 0.0)
    follower: bool = False
