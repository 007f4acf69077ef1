"""Steady level flight of a free-flying aircraft: the trim (docs/trim.md).

In steady level flight at speed U every acceleration vanishes: B flies along G_y at U with no
rotation (omega_B = 0), pitched nose up by theta about B_x, so the flight velocity seen in B is
v_B = U (0, cos theta, -sin theta); the strains q are constant (q_dot = 0); the Peters inflow is steady,
and Eq. 14, A lambda_dot + (y_dot / b) lambda = c w_dot, with lambda_dot = 0 and w_dot = 0 (nothing
accelerates) leaves lambda = 0: the steady strip loads are Eq. 13's quasi-steady ones.  The equations
of motion at zero accelerations, f(q, 0, (v_B, 0, lambda = 0), pose) = 0 (Eq. 10, 17), are then

    f_F(q, theta, delta_e, T) = 0            the structure's static equations (elastic, gravity, aero, thrust)
    f_B,y = f_B,z = 0, f_B,mx = 0            the body's forward and vertical force and pitching moment

in the unknowns q, theta, the elevator deflection delta_e and the thrust T: a square system (the
lateral equations hold by the aircraft's symmetry and are reported, not solved).  Newton's method on
it, with a forward-difference Jacobian refreshed when convergence slows and load stepping (every
load and gravity scaled by lambda_s = 1/n ... 1, each step starting from the last: the rigid-body
balance does not depend on the scale, the deformation grows with it).

Everything is array in, array out; no ROS.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import structure as stc
from .aero.strips import down_sign
from .model import Case
from .solvers import SolverError
from .system import BeamSystem, Pose

# --rigid: every section's stiffness times this; the 16 m HALE wing's tip then bends by millimetres and
# twists by 3e-5 of the trim angle at 25 m/s (its lift changes by less than 1e-4)
RIGID_FACTOR = 1.0e4
ELEVATOR_PREFIX = "elevator"


class TrimSetupError(ValueError):
    """The case cannot be trimmed as given (not free, no aero, no elevator or engine): a usage error."""


class TrimError(SolverError):
    """No trim: Newton did not converge, or the trim needs a control beyond its limits."""


@dataclass(frozen=True)
class TrimResult:
    speed: float  # m/s
    pitch: float  # theta, rad: B's nose-up pitch about B_x (the body angle of attack in level flight)
    root_aoa: float  # rad: theta + the wing's root pitch
    elevator: float  # delta_e, rad, trailing edge down positive
    thrust: float  # N, total over the engines
    q: np.ndarray
    eps: np.ndarray
    kin: stc.Kinematics
    zeta: np.ndarray  # orientation of B (w, x, y, z), B -> G
    v_B: np.ndarray  # flight velocity in B
    residual: float  # largest relative residual (structure, forces / weight, moment / (weight x chord))
    body_residual: np.ndarray  # (6,) f_B at the solution: forces N, moments N m, in B
    inflow_residual: float  # max |Eq. 14 rows| at lambda = 0
    iterations: int
    strip_forces: np.ndarray  # (n_strips, 3) per length, in B
    strip_moments: np.ndarray
    strip_alpha: np.ndarray  # (n_strips,) local angle of attack
    weight: float  # N
    deflections: dict  # {surface: delta} applied
    engines: dict  # {engine: thrust N}
    aero_force: np.ndarray  # (3,) resultant of the strip loads, in G, N
    thrust_force: np.ndarray  # (3,) of the engines, in G, N


@dataclass(frozen=True)
class Controls:
    elevator: tuple[tuple[str, float], ...]  # (surface name, sign): sign -1 on a half whose w_z points down
    engines: tuple[tuple[int, str, np.ndarray], ...]  # (point-load index, name, direction in w)


def rigid_case(case: Case, factor: float = RIGID_FACTOR) -> Case:
    """The case with every section's stiffness times `factor` (the rigid-aircraft comparison)."""
    mems = tuple(replace(m, section=replace(m.section, stiffness=np.asarray(m.section.stiffness) * factor))
                 for m in case.structure.members)
    return replace(case, structure=replace(case.structure, members=mems))


def controls(case: Case, asm: stc.Assembly, elevator: tuple[str, ...] | None = None) -> Controls:
    """The trim's controls: the elevator surfaces (default: every control surface named elevator*) and the
    engines (all of the case's).  A surface on a half whose section normal w_z points down (a left half
    rolled by pi) takes the opposite deflection, so delta_e > 0 is trailing edge down in B on every half."""
    aero = case.aero
    if aero is None:
        raise TrimSetupError("the case has no aero section; trim needs aerodynamics")
    names = [cs.name for cs in aero.control_surfaces]
    chosen = list(elevator) if elevator else [n for n in names if n.startswith(ELEVATOR_PREFIX)]
    for n in chosen:
        if n not in names:
            raise TrimSetupError(f"no control surface named {n!r} (control surfaces: {', '.join(names) or 'none'})")
    if not chosen:
        raise TrimSetupError("no elevator: name a control surface elevator* (aero.control_surfaces) or give --elevator")
    signs = [(n, down_sign(asm, aero.control_surfaces[names.index(n)].member)) for n in chosen]
    if not case.thrust:
        raise TrimSetupError("no engine: level flight needs thrust (loads.thrust)")
    engines = tuple((th.point_load, th.name, np.asarray(th.direction, float)) for th in case.thrust)
    return Controls(tuple(signs), engines)


def _widened(case: Case, surfaces) -> Case:
    """The case with the elevator's deflection limits opened, so that Newton's iterates are not clipped (the
    limits are checked on the solution)."""
    css = tuple(replace(cs, min_deflection=-np.pi / 2, max_deflection=np.pi / 2) if cs.name in surfaces else cs
                for cs in case.aero.control_surfaces)
    return replace(case, aero=replace(case.aero, control_surfaces=css))


def total_mass(case: Case) -> float:
    st = case.structure
    return float(sum(m.length * m.section.mass for m in st.members) + sum(pm.mass for pm in st.point_masses))


def level_flight(theta: float, speed: float):
    """(zeta, v_B) of level flight along G_y at `speed`, pitched nose up by theta about B_x."""
    zeta = np.array([np.cos(0.5 * theta), np.sin(0.5 * theta), 0.0, 0.0])
    v_B = speed * np.array([0.0, np.cos(theta), -np.sin(theta)])
    return zeta, v_B


def trim(case: Case, speed: float | None = None, *, rigid: bool = False, elevator: tuple[str, ...] | None = None,
         tolerance: float = 1e-10, max_iterations: int = 60, load_steps: int | None = None,
         x0: np.ndarray | None = None) -> TrimResult:
    """Steady level flight of the free aircraft `case` at `speed` (default aero.speed).  Raises TrimError."""
    from .solvers import build_system

    if case.structure.boundary != "free":
        raise TrimSetupError("trim needs a free-flying structure (structure.boundary: free)")
    if case.aero is None:
        raise TrimSetupError("the case has no aero section; trim needs aerodynamics")
    U = float(case.aero.speed if speed is None else speed)
    if not (np.isfinite(U) and U > 0):
        raise TrimSetupError(f"the speed must be a positive number, got {U:g}")
    base = rigid_case(case) if rigid else case
    asm0 = stc.assemble(base)
    ctl = controls(base, asm0, elevator)
    work = _widened(base, {n for n, _ in ctl.elevator})
    system, _, _ = build_system(replace(work, modal=replace(work.modal, count=None, indices=())))
    nq, ni = system.nq, system.n_inflow
    zero_q = np.zeros(nq)
    W = total_mass(case) * float(np.linalg.norm(case.structure.gravity))
    if not W > 0:
        raise TrimSetupError("trim needs gravity (structure.gravity) and mass")
    chord = float(case.aero.chord)
    n_eng = len(ctl.engines)

    def inputs_of(delta, T):
        return {"deflections": {n: (s * delta, 0.0) for n, s in ctl.elevator},
                "point_forces": {pl: (T / n_eng) * d for pl, _, d in ctl.engines}}

    def evaluate(x, lam):
        q, theta, delta, T = x[:nq], x[nq], x[nq + 1], x[nq + 2]
        zeta, v_B = level_flight(theta, U)
        u = np.concatenate([v_B, np.zeros(3), np.zeros(ni)])
        return system.evaluate(q, zero_q, u, Pose(zeta=zeta), 0.0, load_scale=lam, with_mass=False,
                               dynamic=True, inputs=inputs_of(delta, T))

    def equations(ev):
        f = ev.f
        return np.concatenate([f[:nq], f[nq + 1:nq + 4]])

    def measures(x, r, lam):
        """(structure: |f_F| / max(|K q|, |f_F - K q|), forces / (lam W), moment / (lam W c))."""
        kq = system.K_q @ x[:nq]
        fs = max(np.linalg.norm(kq), np.linalg.norm(r[:nq] - kq), 1e-12 * W)
        return (np.linalg.norm(r[:nq]) / fs, np.linalg.norm(r[nq:nq + 2]) / (lam * W), abs(r[nq + 2]) / (lam * W * chord))

    def scaled(x, r, lam):
        kq = system.K_q @ x[:nq]
        fs = max(np.linalg.norm(kq), np.linalg.norm(r[:nq] - kq), lam * W)
        return np.concatenate([r[:nq] / fs, r[nq:nq + 2] / (lam * W), r[nq + 2:] / (lam * W * chord)])

    if x0 is None:
        # the rigid wing's strip theory for the start: W = q S 2 pi theta over the lifting span
        S = float(np.sum(system.aero.strip_length * 2.0 * system.aero.b))
        theta0 = W / (0.5 * case.aero.density * U * U * S * 2.0 * np.pi)
        x = np.concatenate([np.zeros(nq), [min(theta0, 0.3), 0.0, 0.0]])
    else:
        x = np.asarray(x0, float).copy()
    n_steps = load_steps if load_steps is not None else (1 if rigid else max(4, case.static.load_steps))
    total = 0
    res = np.inf
    n = nq + 3
    for ls in range(1, n_steps + 1):
        lam = ls / n_steps
        ev = evaluate(x, lam)
        r = equations(ev)
        J = None
        prev = np.inf
        for it in range(1, max_iterations + 1):
            total += 1
            rn = np.linalg.norm(scaled(x, r, lam))
            if J is None or rn > 0.1 * prev:
                J = np.empty((n, n))
                for j in range(n):
                    h = 1e-7 * max(1.0, abs(x[j]))
                    xp = x.copy()
                    xp[j] += h
                    J[:, j] = (equations(evaluate(xp, lam)) - r) / h
            prev = rn
            try:
                dx = -np.linalg.solve(J, r)
            except np.linalg.LinAlgError:
                raise TrimError(f"the trim Jacobian is singular (load step {ls}/{n_steps})") from None
            # backtracking: a full step that raises the residual is halved (large deflections at low speed)
            step = 1.0
            for _ in range(8):
                xn = x + step * dx
                evn = evaluate(xn, lam)
                rn_new = equations(evn)
                if np.all(np.isfinite(rn_new)) and np.linalg.norm(scaled(xn, rn_new, lam)) < max(rn, 1e-300) * (1 + 1e-12):
                    break
                step *= 0.5
            x, ev, r = xn, evn, rn_new
            res = max(measures(x, r, lam))
            if not np.isfinite(res):
                raise TrimError(f"trim Newton diverged in load step {ls}/{n_steps}")
            if res < tolerance:
                break
        else:
            raise TrimError(f"trim Newton did not converge in load step {ls}/{n_steps}: relative residual {res:.3e}")
    q, theta, delta, T = x[:nq], float(x[nq]), float(x[nq + 1]), float(x[nq + 2])
    # the controls' limits, on the solution
    for n, s in ctl.elevator:
        cs = next(c for c in case.aero.control_surfaces if c.name == n)
        if not cs.min_deflection <= s * delta <= cs.max_deflection:
            raise TrimError(f"trim needs {n} at {s * delta:.4g} rad, beyond its limits [{cs.min_deflection:g}, "
                            f"{cs.max_deflection:g}] rad (aero.control_surfaces)")
    slack = 1e-9 * W  # Newton's round-off about a thrust of zero (an aircraft without drag)
    for _, name, _ in ctl.engines:
        th = next(t for t in case.thrust if t.name == name)
        if not th.min_thrust - slack <= T / n_eng <= th.max_thrust + slack:
            raise TrimError(f"trim needs {T / n_eng:.4g} N of engine {name!r}, beyond its limits "
                            f"[{th.min_thrust:g}, {th.max_thrust:g}] N (loads.thrust)")
    zeta, v_B = level_flight(theta, U)
    aev = ev.aero
    C_GB = Pose(zeta=zeta).C_GB
    aero_force = C_GB @ (np.asarray(aev.strip_forces).T @ system.aero.strip_length)
    kin = stc.kinematics(system.asm, ev.eps.copy())
    Nn = system.asm.n_nodes
    thrust_force = sum(C_GB @ kin.G_st[Nn + pl, :3, :3] @ ((T / n_eng) * d) for pl, _, d in ctl.engines)
    wing = system.asm.structure.members[case.aero.members[0]]
    return TrimResult(
        speed=U, pitch=theta, root_aoa=theta + wing.pitch, elevator=delta, thrust=T, q=q.copy(),
        eps=ev.eps.copy(), kin=kin, zeta=zeta, v_B=v_B, residual=float(res),
        body_residual=ev.f[nq:nq + 6].copy(), inflow_residual=float(np.max(np.abs(ev.f[nq + 6:]), initial=0.0)),
        iterations=total, strip_forces=np.array(aev.strip_forces), strip_moments=np.array(aev.strip_moments),
        strip_alpha=np.array(aev.alpha), weight=W,
        deflections={n: s * delta for n, s in ctl.elevator},
        engines={name: T / n_eng for _, name, _ in ctl.engines}, aero_force=aero_force,
        thrust_force=np.asarray(thrust_force, float))


def trimmed_case(case: Case, res: TrimResult, rigid: bool = False) -> Case:
    """The case flying the trim: its elevator deflected and its engines set to the trim's values, B's
    initial velocity and orientation those of the level flight, so that a transient from the trim state
    (`initial_state`) runs with the controls that hold it."""
    base = rigid_case(case) if rigid else case
    css = tuple(replace(cs, deflection=res.deflections.get(cs.name, cs.deflection)) for cs in base.aero.control_surfaces)
    pls = list(base.point_loads)
    ths = []
    for th in base.thrust:
        T = res.engines[th.name]
        pl = pls[th.point_load]
        pls[th.point_load] = replace(pl, force=tuple(float(v) for v in T * np.asarray(th.direction, float)),
                                     time=replace(pl.time, kind="constant"))
        ths.append(replace(th, thrust=T))
    body = replace(base.body, velocity=tuple(float(v) for v in res.v_B), angular_velocity=(0.0, 0.0, 0.0),
                   orientation=tuple(float(v) for v in res.zeta))
    return replace(base, aero=replace(base.aero, control_surfaces=css), point_loads=tuple(pls), thrust=tuple(ths),
                   body=body)


def initial_state(system: BeamSystem, res: TrimResult, P_B=(0.0, 0.0, 0.0)):
    """The integrator's state at the trim: strains q, no strain rates, v_B, omega_B = 0, lambda = 0."""
    from .integrators import generalized_alpha as ga
    nq = system.nq
    if system.T is not None:
        q = system.q_of_eps(res.eps)
    else:
        q = res.q
    u0 = np.concatenate([res.v_B, np.zeros(3), np.zeros(system.n_inflow)])
    return ga.initial_state(system, q, np.zeros(nq), u0, Pose(zeta=res.zeta, P_B=np.asarray(P_B, float)), 0.0)


def controls_match(case: Case, res: TrimResult, rtol: float = 1e-6) -> bool:
    """Whether the case flies with the trim's elevator deflections and engine thrusts."""
    ok = all(abs(cs.deflection - res.deflections[cs.name]) <= rtol * max(1.0, abs(res.deflections[cs.name]))
             for cs in case.aero.control_surfaces if cs.name in res.deflections)
    tol = rtol * max(1.0, res.weight)
    return ok and all(abs(th.thrust - res.engines[th.name]) <= tol
                      and case.point_loads[th.point_load].time.kind == "constant" for th in case.thrust)


def flying_case(case: Case) -> Case:
    """The case with its controls at the trim of its aero.speed (transient.initial: trim): what a transient
    from the trim state runs with."""
    return trimmed_case(case, trim(case))
