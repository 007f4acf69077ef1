"""Stage 0 of a step: the flat arrays a case's structure is laid out in, built once.

The compiled stages take only arrays and scalars.  This module turns a
`structure.Assembly` (and a modal basis T, if any) into one `Layout` named tuple:

elements  e = 0..E-1, all members in order, each member's elements from root to tip
          (a topologically sorted tree: `el_parent[e]` is the element whose end frame
          is e's start frame, -1 where e starts at its member's root frame in B; a member
          hung from another (Member.parent) starts at the parent's element that ends at the
          joint, its root frame then being the joint's offset in that element's end frame,
          and a parent member is listed before the members hung from it)
nodes     n = 0..Nn-1, the paper's three nodes per element (shared ends), members in
          order: the member root node, then (mid, end) of every element
stations  the nodes, then one station per point load (arbitrary arc length)
segments  half elements between two neighbouring nodes: the mass (Eq. 8, h linear
          between nodes) and the linear load integration (B^F, B^M of Eq. 12) act on them;
          then one per point mass, on the two nodes around it (structure.point_mass_segment),
          with zero length so that it carries mass only

Shapes: frames (K, 4, 4), twists (K, 6) as (omega; v), Jacobian twists (., 6, 4) per
unit strain (eps_x, kappa_x, kappa_y, kappa_z), h in the paper's order (p, w_x, w_y, w_z)
as (Nn, 4, 3).
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

Layout = namedtuple("Layout", [
    "el_ds",         # (E,) element length
    "el_parent",     # (E,) int: element upstream of e, -1 at a member root
    "el_member",     # (E,) int
    "el_mid",        # (E,) int: station/node index of the element's mid node
    "el_end",        # (E,) int: station/node index of the element's end node
    "roots",         # (C, 4, 4) member root frames: in B, or for a hung member in the joint's frame
    "root_node",     # (C,) int: node index of each member's root
    "st_el",         # (K,) int: element of each station (the root node: element 0 of its member)
    "st_sigma",      # (K,) arc length of the station into its element
    "n_nodes",       # int
    "seg_a",         # (S,) int: first node of each segment
    "seg_b",         # (S,) int: second node
    "seg_w",         # (S,) segment length (half an element; 0 for a point mass)
    "seg_H",         # (S, 2, 2, 4, 4) mass on h: block [i, j] couples the segment's node i to node j
                     # (w lin_ij Section.h_mass on a half element, N_i N_j PointMass.h_mass for a point mass)
    "K_el",          # (E, 4, 4) element stiffness K ds (Eq. 8)
    "damping",       # float: mu of C = mu K
    "eps0",          # (E, 4) initial strains
])


# h linear between a half element's two nodes (Eq. 8): int N_i N_j ds = w lin_ij
_LIN = np.array([[1.0 / 3.0, 1.0 / 6.0], [1.0 / 6.0, 1.0 / 3.0]])


def joint(st, chains, first, el_parent, roots, c) -> tuple[int, np.ndarray]:
    """(element upstream of member c's first element, c's root frame) as the Layout holds them, members
    before c already laid out.  A member hung at station s of its parent starts at the end of the parent's
    element ending at s (s must be an element end: the joint is a node of the parent's mesh); at s = 0 it
    shares the parent's own start, its joint offset composed with the parent's."""
    mem, ch = st.members[c], chains[c]
    if mem.parent < 0:
        return -1, ch.root
    if not 0 <= mem.parent < c:
        raise ValueError(f"member {mem.name!r}: its parent must be listed before it")
    ds = chains[mem.parent].ds
    k = int(round(mem.parent_s / ds))
    if abs(k * ds - mem.parent_s) > 1e-9 * max(ds, 1.0):
        raise ValueError(f"member {mem.name!r}: root s = {mem.parent_s:g} is not an element end of its parent")
    if k > 0:
        return first[mem.parent] + k - 1, ch.root
    return el_parent[first[mem.parent]], roots[mem.parent] @ ch.root


def build(asm) -> Layout:
    """The Layout of a structure.Assembly."""
    st = asm.structure
    el_ds, el_parent, el_member, el_mid, el_end = [], [], [], [], []
    roots, root_node, st_el, st_sigma = [], [], [], []
    seg_a, seg_b, seg_w, seg_H, K_el = [], [], [], [], []
    e0 = 0
    first = []
    for c, (mem, ch, off) in enumerate(zip(st.members, asm.chains, asm.node_offsets)):
        n = ch.n_elements
        first.append(e0)
        up, root = joint(st, asm.chains, first, el_parent, roots, c)
        roots.append(root)
        root_node.append(off)
        st_el.append(e0)
        st_sigma.append(0.0)
        H = mem.section.h_mass()
        half = 0.5 * ch.ds
        H_seg = half * np.einsum("ij,rc->ijrc", _LIN, H)
        Kel = np.asarray(mem.section.stiffness, float) * ch.ds
        for e in range(n):
            el_ds.append(ch.ds)
            el_parent.append(e0 + e - 1 if e > 0 else up)
            el_member.append(c)
            el_mid.append(off + 2 * e + 1)
            el_end.append(off + 2 * e + 2)
            st_el += [e0 + e, e0 + e]
            st_sigma += [0.5 * ch.ds, ch.ds]
            K_el.append(Kel)
            for s in range(2):
                seg_a.append(off + 2 * e + s)
                seg_b.append(off + 2 * e + s + 1)
                seg_w.append(half)
                seg_H.append(H_seg)
        e0 += n
    from ..structure import point_mass_segment
    for pm in st.point_masses:
        na, nb, Na, Nb = point_mass_segment(pm, asm.chains[pm.member], asm.node_offsets[pm.member])
        N = np.array([Na, Nb])
        seg_a.append(na)
        seg_b.append(nb)
        seg_w.append(0.0)
        seg_H.append(np.einsum("i,j,rc->ijrc", N, N, pm.h_mass()))
    # point-load stations after the nodes, in the order of asm.point_loads
    for pl in asm.point_loads:
        ch = asm.chains[pl.member]
        first = sum(m.elements for m in st.members[:pl.member])
        e = min(int(np.floor(pl.s / ch.ds)), ch.n_elements - 1)
        st_el.append(first + e)
        st_sigma.append(pl.s - e * ch.ds)
    i = np.int64
    return Layout(
        el_ds=np.array(el_ds, float), el_parent=np.array(el_parent, i),
        el_member=np.array(el_member, i), el_mid=np.array(el_mid, i), el_end=np.array(el_end, i),
        roots=np.array(roots, float).reshape(-1, 4, 4), root_node=np.array(root_node, i),
        st_el=np.array(st_el, i), st_sigma=np.array(st_sigma, float), n_nodes=int(asm.n_nodes),
        seg_a=np.array(seg_a, i), seg_b=np.array(seg_b, i), seg_w=np.array(seg_w, float),
        seg_H=np.array(seg_H, float).reshape(-1, 2, 2, 4, 4), K_el=np.array(K_el, float).reshape(-1, 4, 4),
        damping=float(st.damping), eps0=np.asarray(asm.eps0, float).reshape(-1, 4).copy(),
    )
