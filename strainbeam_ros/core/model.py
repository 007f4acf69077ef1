"""The typed case: frozen dataclasses in SI units, built by `strainbeam_ros.config`.

Frames (paper Section II.A): the body frame B has B_x along the right wing,
B_y forward and B_z up; each member's local frame w has w_x along the
reference line, w_y toward the leading edge and w_z normal to the section.
Strains are ordered (eps_x, kappa_x, kappa_y, kappa_z) (Eq. 2): extension,
twist, bending about w_y (flat), bending about w_z (edge).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

STRAIN_NAMES = ("extension", "torsion", "flat_bending", "edge_bending")


@dataclass(frozen=True)
class Section:
    stiffness: np.ndarray  # (4, 4) N, N m, N m^2 in strain order; couplings allowed
    mass: float  # kg/m
    cg: tuple[float, float] = (0.0, 0.0)  # c.g. offset from the reference axis along (w_y, w_z), m
    # rotational inertias per unit length about the c.g.: torsion (about w_x),
    # flat bending (about w_y), edge bending (about w_z), kg m
    inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def h_mass(self) -> np.ndarray:
        """4x4 coefficients of the per-length mass on h = (p, w_x, w_y, w_z) (to be kron'd with I3).

        Kinetic energy = 1/2 sum_ab M_ab w_a_dot . w_b_dot; with director inertias
        J_a the rotary inertia about axis x is J_y + J_z, etc., so three independent
        section inertias map to J = ((I_f + I_e - I_t), (I_t + I_e - I_f), (I_t + I_f - I_e)) / 2.
        """
        m = self.mass
        yc, zc = self.cg
        It, If, Ie = self.inertia
        Jx = 0.5 * (If + Ie - It)
        Jy = 0.5 * (It + Ie - If)
        Jz = 0.5 * (It + If - Ie)
        return np.array(
            [
                [m, 0.0, m * yc, m * zc],
                [0.0, Jx, 0.0, 0.0],
                [m * yc, 0.0, Jy + m * yc * yc, m * yc * zc],
                [m * zc, 0.0, m * yc * zc, Jz + m * zc * zc],
            ]
        )


@dataclass(frozen=True)
class PointMass:
    """A payload, pod or engine: a rigid body of mass `mass` (kg) whose centre sits at `offset` (m, in the
    local frame w at arc length s) from the reference line, with `inertia` (kg m^2, 3x3, about its centre,
    in w).  It is carried by the nodal h of the element around s (structure.point_mass_segment)."""

    name: str
    member: int  # index into Structure.members
    s: float  # arc length from the member root, m
    mass: float  # kg
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (along w_x, w_y, w_z), m
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # 3x3 about the centre, in w

    def h_mass(self) -> np.ndarray:
        """4x4 coefficients of the body's kinetic energy on h = (p, w_x, w_y, w_z) at its station (to be
        kron'd with I3), the lumped counterpart of Section.h_mass: a material point at p + sum_a xi_a w_a has
        r_dot = p_dot + sum_a xi_a w_a_dot, so T = 1/2 sum_ab H_ab h_a_dot . h_b_dot with
        H = [[m, m c^T], [m c, m c c^T + J]], c the offset and J = tr(I)/2 1 - I the body's second moments
        about its centre (I = tr(J) 1 - J for a rigid body)."""
        m = float(self.mass)
        c = np.asarray(self.offset, float)
        I = np.asarray(self.inertia, float)
        J = 0.5 * np.trace(I) * np.eye(3) - I
        H = np.empty((4, 4))
        H[0, 0] = m
        H[0, 1:] = H[1:, 0] = m * c
        H[1:, 1:] = m * np.outer(c, c) + J
        return H


@dataclass(frozen=True)
class Member:
    name: str
    length: float
    elements: int
    section: Section
    root_position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # in B, or in the parent's w at the joint; m
    sweep: float = 0.0  # rad
    dihedral: float = 0.0  # rad
    pitch: float = 0.0  # rad
    initial_strain: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # eps^0
    # a member hung from another (a tree): its root sits at arc length parent_s of member `parent` (an index
    # before this one), offset by root_position and rotated by `orientation` (unit quaternion x, y, z, w) from
    # the parent's local frame w there; sweep/dihedral/pitch are then unused.  parent = -1: hung from B.
    parent: int = -1
    parent_s: float = 0.0
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class TimeFunction:
    """Load history factor f(t); zero before `start` (Eq. 24 for kind='sine')."""

    kind: str = "constant"  # constant | sine | step | ramp
    frequency: float = 0.0  # rad/s (sine)
    phase: float = 0.0  # rad (sine)
    start: float = 0.0  # s
    duration: float = 0.0  # s (ramp time)

    def __call__(self, t: float) -> float:
        from .step.s2_loads import time_factor
        return float(time_factor(*self.row, float(t)))

    @property
    def row(self) -> tuple:
        """(kind code, frequency, phase, start, duration) as the compiled step takes it."""
        from .step.s2_loads import TIME_KINDS
        if self.kind not in TIME_KINDS:
            raise ValueError(self.kind)
        return (TIME_KINDS.index(self.kind), float(self.frequency), float(self.phase), float(self.start),
                float(self.duration))


@dataclass(frozen=True)
class PointLoad:
    name: str
    member: int  # index into Structure.members
    s: float  # arc length from the member root, m
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N m
    follower: bool = False  # dead: fixed in G; follower: fixed in the local w frame
    time: TimeFunction = field(default_factory=TimeFunction)


@dataclass(frozen=True)
class Thrust:
    """An engine or propeller: a follower force of magnitude `thrust` along the unit `direction` of the local
    frame w at its station (it turns with the structure).  It is carried by the follower point load
    Case.point_loads[point_load] (force = thrust * direction, the case's schedule `time`), whose magnitude a
    run may command within [min_thrust, max_thrust] at up to max_rate (core.thrust)."""

    name: str
    point_load: int  # index into Case.point_loads
    direction: tuple[float, float, float] = (0.0, 1.0, 0.0)  # unit, in w: w_y is forward on a wing member
    thrust: float = 0.0  # N, the initial (and uncommanded) magnitude
    min_thrust: float = 0.0  # N
    max_thrust: float = math.inf  # N
    max_rate: float = math.inf  # N/s, of a commanded change


@dataclass(frozen=True)
class DistributedLoad:
    name: str
    member: int
    s_start: float
    s_end: float
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N/m
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N m/m
    follower: bool = False
    time: TimeFunction = field(default_factory=TimeFunction)


@dataclass(frozen=True)
class Structure:
    members: tuple[Member, ...]
    boundary: str = "clamped"  # clamped: B fixed in G; free: B has six rigid-body DOF (Eq. 17)
    damping: float = 0.0  # stiffness-proportional coefficient mu, C = mu K, s
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # in G, m/s^2
    point_masses: tuple[PointMass, ...] = ()

    @property
    def n_strains(self) -> int:
        return 4 * sum(m.elements for m in self.members)


@dataclass(frozen=True)
class ModalSettings:
    count: int | None = None  # None: full FEM
    kinds: tuple[str, ...] = ()  # subset of STRAIN_NAMES; empty = all
    symmetry: str = "any"  # any | symmetric | antisymmetric (mirrored member pairs)
    indices: tuple[int, ...] = ()  # explicit 1-based mode numbers (ascending frequency), overrides kinds
    about: str = "undeformed"  # undeformed | deformed (about the static solution of the case)


@dataclass(frozen=True)
class StaticSettings:
    load_steps: int = 1
    max_iterations: int = 50
    tolerance: float = 1e-9  # relative residual
    tangent: str = "full"  # full: K - dR/deps; constant: K only (paper's constant stiffness)


@dataclass(frozen=True)
class TransientSettings:
    duration: float = 1.0  # s
    dt: float = 1e-3  # s
    rho_inf: float = 0.9  # generalized-alpha spectral radius at infinite frequency
    max_iterations: int = 30
    tolerance: float = 1e-6  # relative size of the last acceleration correction (or residual)
    output_every: int = 1
    initial: str = "rest"  # rest | static (start from the static solution of the case loads at t=0)
    # initial vertical tip velocity (m/s, in G) given to the start state along the first mode shape:
    # an unstable equilibrium needs a seed to depart from (0: start exactly at rest or at the static state)
    perturbation: float = 0.0


@dataclass(frozen=True)
class BodyInitial:
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # v_B, in B
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # omega_B, in B
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # P_B in G
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # quaternion (w, x, y, z), B -> G


@dataclass(frozen=True)
class ControlSurface:
    """Trailing-edge flap over a span range of a lifting member (hinge at a chord fraction from the LE)."""

    name: str
    member: int
    s_start: float
    s_end: float
    hinge: float  # x_h / c from the leading edge, 0 < hinge < 1
    deflection: float = 0.0  # rad, trailing edge down positive (the default input)
    min_deflection: float = -0.5
    max_deflection: float = 0.5


@dataclass(frozen=True)
class Control:
    """A named control that drives several control surfaces at once (ailerons linked antisymmetrically, both
    halves of an elevator): surface i deflects by gain_i times the control, trailing edge down in B positive
    (a surface on a half whose section normal w_z points down, a left half rolled by pi, takes the opposite
    sign in its own frame, as the trim's elevator does: aero.strips.down_sign)."""

    name: str
    surfaces: tuple[tuple[int, float], ...]  # (index into Aero.control_surfaces, gain)
    min_deflection: float = -0.5  # rad, of the control (each surface is clipped to its own limits too)
    max_deflection: float = 0.5


@dataclass(frozen=True)
class Gust:
    """Discrete 1-cosine vertical gust convected with the flow (none when amplitude = 0)."""

    amplitude: float = 0.0  # m/s, up positive
    length: float = 10.0  # m
    start: float = 0.0  # m ahead of the B origin where the gust begins at t = 0


@dataclass(frozen=True)
class Turbulence:
    """Dryden vertical turbulence, frozen and convected with the flow (none when sigma = 0)."""

    sigma: float = 0.0  # rms vertical gust velocity, m/s
    length_scale: float = 533.4  # m (MIL-HDBK-1797 above 2000 ft: 1750 ft)
    seed: int = 0
    sample_dt: float = 0.005  # s, time step of the exactly discretized shaping filter


@dataclass(frozen=True)
class Aero:
    """Strip-theory unsteady aerodynamics (paper II.E): one strip per element of each lifting member."""

    speed: float  # freestream U, m/s; the air flows along -B_y (the wing faces +B_y)
    density: float  # kg/m^3
    chord: float  # m
    reference_axis: float = 0.5  # beam reference line, chord fraction from the leading edge
    members: tuple[int, ...] = (0,)
    inflow_states: int = 6  # Peters states per strip
    control_surfaces: tuple[ControlSurface, ...] = ()
    controls: tuple[Control, ...] = ()  # named links of several surfaces, commanded like a surface
    gust: Gust = field(default_factory=Gust)
    turbulence: Turbulence = field(default_factory=Turbulence)
    # finite-span correction of each strip's loads, F = (2/pi) acos(exp(-(pi/2)(L - s)/b)), off by default
    tip_loss: bool = False
    wind_input: bool = False  # accept a uniform wind (m/s, in G) as a run-time input ("wind" in inputs)
    # lifting members whose section differs from (chord, reference_axis): (member index, chord m, reference axis)
    planform: tuple[tuple[int, float, float], ...] = ()
    # Eq. 13's drag-direction force d_mc (Eq. 16 along the motion): off to compare with models without it
    drag: bool = True

    def chord_of(self, member: int) -> float:
        return next((c for m, c, _ in self.planform if m == member), self.chord)

    def reference_axis_of(self, member: int) -> float:
        return next((a for m, _, a in self.planform if m == member), self.reference_axis)


@dataclass(frozen=True)
class Case:
    name: str
    structure: Structure
    point_loads: tuple[PointLoad, ...] = ()
    distributed_loads: tuple[DistributedLoad, ...] = ()
    static: StaticSettings = field(default_factory=StaticSettings)
    transient: TransientSettings = field(default_factory=TransientSettings)
    modal: ModalSettings = field(default_factory=ModalSettings)
    body: BodyInitial = field(default_factory=BodyInitial)
    tip_member: int = 0
    description: str = ""
    aero: Aero | None = None
    gauges: tuple = ()  # core.sensors.GaugeSpec, the case's virtual strain gauges
    thrust: tuple[Thrust, ...] = ()  # engines, each on one of point_loads
