"""Virtual strain gauges on the strain-based beam: pure, explicit-state and seeded.

Surface strain (`surface_strain`)
    A gauge sits at the point (y, z) of the section, in the member's local
    (w_y, w_z) frame, at arc length s.  With the element strains
    eps = (eps_x, kappa_x, kappa_y, kappa_z) and the conventions of
    `model`/`kinematics` (kappa_y > 0 bends toward -w_z, stretching fibres at
    +z; kappa_z > 0 bends toward +w_y, compressing fibres at +y) the axial fibre
    strain is

        e = eps_x + z kappa_y - y kappa_z.

    Twist is read through the THIN-WALLED / CIRCULAR-SECTION APPROXIMATION:
    the engineering shear strain at the gauge is gamma = kappa_x r with
    r = sqrt(y^2 + z^2), i.e. Saint-Venant torsion of a circular (or thin-walled
    closed, wall through the gauge) section with no warping.  It is positive in
    the surface axes (w_x, e_theta), e_theta = (-z, y) / r being the
    circumferential direction right-handed about w_x.  For real non-circular
    sections this is only an estimate; use "axial" gauges where it matters.

    A "+45" gauge lies at +45 deg from w_x toward e_theta, a "-45" gauge at
    -45 deg.  With the transverse strain -poisson e (uniaxial stress from
    e) the plane strain transformation gives

        axial: e,     +45: e (1 - poisson) / 2 + gamma / 2,     -45: e (1 - poisson) / 2 - gamma / 2.

Element lookup (`element_at`, `true_readings`)
    Strains are constant per element; the gauge reads the element containing
    s.  At an element boundary (s = k ds, within a relative 1e-9) the element
    on the ROOT side, k - 1, is used (element 0 at s = 0).

Signal chain (`GaugeBank.update`), in this order per gauge:
    1. anti-alias low-pass, first order, y' = (x - y) 2 pi fc, integrated
       exactly over each step with the input held at its NEW value over
       (t_prev, t]:  y = x + (y_prev - x) exp(-2 pi fc dt).  Off if fc = 0.
       The filter starts from `initial_values` (default 0: a gauge zeroed at rest).
    2. sampling on the grid t0 + k / sample_rate: the first update with
       t >= the next grid time takes a sample of the filter output at that
       update time (sample instants are therefore quantised to update times; the
       grid itself does not drift).  sample_rate = 0: a sample every update.
    3. transport delay: the output is the most recent sample taken at least
       `delay` seconds before t; there is none at first, and the reading is then
       NaN and invalid.
    4. bias + Gaussian noise N(0, noise_sigma^2), one draw per output sample.
    5. quantization: rounded to the nearest multiple of `quantization`.
    The reading is held (zero-order hold, noise not redrawn) between output
    samples; `valid` is True exactly on the updates where a new output sample
    appears (with delay 0, the updates where a sample is taken).

Noise reproducibility: draw k of a gauge is a pure function of (seed, name, k)
(the stream is keyed by numpy's SeedSequence on the seed and the name's bytes,
generated in cached read-only blocks), so the same spec gives the same sequence
whatever the bank or call history, and gauges with different names are
independent even when they share a seed.  The state holds only draw counters.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

DIRECTIONS = ("axial", "+45", "-45")
_DIR_SIGN = {"axial": 0.0, "+45": 1.0, "-45": -1.0}
TIME_TOL = 1e-9  # s; sample-grid and delay comparisons
_BOUNDARY_TOL = 1e-9  # relative, in elements
_NOISE_BLOCK = 1024


@dataclass(frozen=True)
class GaugeSpec:
    name: str
    member: int
    s: float  # arc length from the member root, m
    y: float  # section point along w_y, m
    z: float  # section point along w_z, m
    direction: str  # "axial", "+45", "-45"
    poisson: float = 0.3
    noise_sigma: float = 0.0  # strain
    bias: float = 0.0  # strain
    sample_rate: float = 0.0  # Hz; 0 = every update
    filter_cutoff: float = 0.0  # Hz; 0 = no filter
    quantization: float = 0.0  # strain per count; 0 = off
    delay: float = 0.0  # s
    seed: int = 0

    def __post_init__(self):
        if self.direction not in DIRECTIONS:
            raise ValueError(f"gauge {self.name!r}: direction must be one of {DIRECTIONS}, got {self.direction!r}")
        for f in ("noise_sigma", "sample_rate", "filter_cutoff", "quantization", "delay", "s"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"gauge {self.name!r}: {f} must be finite and >= 0, got {v}")
        if not -1.0 < self.poisson <= 0.5:
            raise ValueError(f"gauge {self.name!r}: poisson must be in (-1, 0.5], got {self.poisson}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"gauge {self.name!r}: seed must be a non-negative integer, got {self.seed}")
        if int(self.member) != self.member or self.member < 0:
            raise ValueError(f"gauge {self.name!r}: member must be a non-negative integer, got {self.member}")


def surface_strain(eps_element, y, z, direction, poisson=0.3):
    """Strain read by gauges at (y, z) of sections with strains eps_element.

    eps_element: (4,) or (n, 4); y, z, poisson: scalars or (n,); direction: a
    string or a sequence of n strings.  Returns a float for scalar inputs, else
    (n,).  See the module docstring for the formulas and the torsion
    approximation (gamma = kappa_x sqrt(y^2 + z^2)).
    """
    eps = np.asarray(eps_element, float)
    if eps.shape[-1] != 4:
        raise ValueError(f"eps_element must have last dimension 4, got shape {eps.shape}")
    if isinstance(direction, str):
        sign = _dir_sign(direction)
    else:
        sign = np.array([_dir_sign(d) for d in direction])
    y = np.asarray(y, float)
    z = np.asarray(z, float)
    nu = np.asarray(poisson, float)
    ex, kx, ky, kz = (eps[..., i] for i in range(4))
    e = ex + z * ky - y * kz
    gamma = kx * np.hypot(y, z)
    out = np.where(sign == 0.0, e, 0.5 * e * (1.0 - nu) + 0.5 * sign * gamma)
    return float(out) if out.ndim == 0 else out


def _dir_sign(d: str) -> float:
    try:
        return _DIR_SIGN[d]
    except KeyError:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {d!r}") from None


def element_at(s, length: float, n_elements: int):
    """Index of the element containing arc length s (scalar or array).

    Elements are [k ds, (k+1) ds] with ds = length / n_elements; at a boundary
    (within a relative 1e-9 of an element) the root-side element k - 1 is
    returned, and element 0 at s = 0.  Raises ValueError outside [0, length].
    """
    s_arr = np.asarray(s, float)
    q = s_arr * (n_elements / length)
    if np.any(q < -_BOUNDARY_TOL) or np.any(q > n_elements + _BOUNDARY_TOL):
        raise ValueError(f"arc length {s} outside the member [0, {length}]")
    k = np.round(q)
    on_boundary = np.abs(q - k) <= _BOUNDARY_TOL * np.maximum(1.0, np.abs(q))
    e = np.where(on_boundary, k - 1, np.floor(q))
    e = np.clip(e, 0, n_elements - 1).astype(int)
    return int(e) if e.ndim == 0 else e


def reading_matrix(specs, member_lengths, member_elements, member_offsets) -> np.ndarray:
    """(n_gauges, n_eps) W with noise-free readings = W eps for the whole strain vector eps (members'
    (4 n_m,) blocks at member_offsets, element-major (eps_x, kx, ky, kz)): a reading is linear in the strains
    of the element that holds the gauge (surface_strain), so its row is surface_strain of the four unit
    strains placed there (root side at element boundaries, see `element_at`)."""
    specs = tuple(specs)
    n_eps = int(sum(4 * int(n) for n in member_elements))
    W = np.zeros((len(specs), n_eps))
    unit = np.eye(4)
    for i, g in enumerate(specs):
        m = g.member
        if m >= len(member_elements):
            raise ValueError(f"gauge {g.name!r}: member {m} does not exist ({len(member_elements)} members)")
        n = int(member_elements[m])
        e = element_at(g.s, float(member_lengths[m]), n)
        c = int(member_offsets[m]) + 4 * e
        W[i, c:c + 4] = surface_strain(unit, [g.y] * 4, [g.z] * 4, [g.direction] * 4, [g.poisson] * 4)
    return W


def true_readings(specs, eps_by_member, member_lengths, member_elements) -> np.ndarray:
    """Noise-free strain at each gauge, (n_gauges,).

    eps_by_member[m] is member m's (4 n_m,) strain vector (element-major,
    (eps_x, kx, ky, kz) per element); each gauge reads the element containing
    its s (root side at boundaries, see `element_at`).
    """
    specs = tuple(specs)
    if not specs:
        return np.zeros(0)
    offsets = np.concatenate([[0], np.cumsum([4 * int(n) for n in member_elements])[:-1]])
    W = reading_matrix(specs, member_lengths, member_elements, offsets)
    eps = np.concatenate([np.asarray(e, float).reshape(-1) for e in eps_by_member])
    return W @ eps


@functools.lru_cache(maxsize=512)
def _noise_block(seed: int, name: str, block: int) -> np.ndarray:
    """Standard normals for draws block*B .. block*B + B - 1 of one gauge (read-only)."""
    ss = np.random.SeedSequence([int(seed), block, len(name), *name.encode("utf-8")])
    a = np.random.default_rng(ss).standard_normal(_NOISE_BLOCK)
    a.setflags(write=False)
    return a


def standard_normal_draw(seed: int, name: str, k: int) -> float:
    """Draw k (0-based) of the standard normal stream of the gauge (seed, name)."""
    return float(_noise_block(int(seed), name, k // _NOISE_BLOCK)[k % _NOISE_BLOCK])


@dataclass(frozen=True)
class GaugeState:
    """Explicit state of a bank of gauges; never mutated (update returns a new one)."""

    t0: float  # origin of the sampling grids
    t: float  # time of the last update (t0 before the first)
    filt: np.ndarray  # (n,) low-pass filter outputs
    next_sample: np.ndarray  # (n,) int: index k of the next sample time t0 + k / sample_rate
    buffer: tuple  # per gauge: tuple of (sample time, value) awaiting the transport delay
    out_time: np.ndarray  # (n,) sample time of the sample currently output (-inf: none yet)
    held: np.ndarray  # (n,) held readings (NaN until the first output)
    draws: np.ndarray  # (n,) int: noise draws used so far


class GaugeBank:
    """Pure functions over (specs, GaugeState); see the module docstring for the signal chain."""

    @staticmethod
    def init_state(specs, t0: float = 0.0, initial_values=None) -> GaugeState:
        specs = tuple(specs)
        names = [g.name for g in specs]
        if len(set(names)) != len(names):
            raise ValueError(f"gauge names must be unique, got {names}")
        n = len(specs)
        filt = np.zeros(n) if initial_values is None else np.array(initial_values, float).reshape(n)
        filt.setflags(write=False)
        return GaugeState(
            t0=float(t0), t=float(t0), filt=filt,
            next_sample=np.zeros(n, int), buffer=tuple(() for _ in specs),
            out_time=np.full(n, -np.inf), held=np.full(n, np.nan), draws=np.zeros(n, int),
        )

    @staticmethod
    def update(specs, state: GaugeState, t: float, true_values):
        """Advance to time t with the true strains true_values (n,).

        Returns (new_state, readings (n,), valid (n,) bool).  t must not
        decrease; t equal to the last update time (e.g. a first call at t0) is
        allowed and leaves the filter unchanged.
        """
        specs = tuple(specs)
        n = len(specs)
        t = float(t)
        x = np.asarray(true_values, float).reshape(n)
        dt = t - state.t
        if dt < -TIME_TOL:
            raise ValueError(f"time went backwards: {t} after {state.t}")
        dt = max(dt, 0.0)

        fc = np.array([g.filter_cutoff for g in specs])
        decay = np.exp(-2.0 * np.pi * fc * dt)
        filt = np.where(fc > 0.0, x + (state.filt - x) * decay, x)

        next_sample = state.next_sample.copy()
        out_time = state.out_time.copy()
        held = state.held.copy()
        draws = state.draws.copy()
        valid = np.zeros(n, bool)
        buffers = []
        for i, g in enumerate(specs):
            buf = state.buffer[i]
            # 2. sampling
            if g.sample_rate == 0.0:
                buf = buf + ((t, float(filt[i])),)
            elif t >= state.t0 + next_sample[i] / g.sample_rate - TIME_TOL:
                buf = buf + ((t, float(filt[i])),)
                next_sample[i] = math.floor((t - state.t0 + TIME_TOL) * g.sample_rate) + 1
            # 3. transport delay: latest sample at least `delay` old
            cutoff = t - g.delay + TIME_TOL
            j = -1
            for k, (ts, _) in enumerate(buf):
                if ts <= cutoff:
                    j = k
                else:
                    break
            if j >= 0:
                ts, v = buf[j]
                buf = buf[j + 1:]
                if ts > out_time[i]:
                    out_time[i] = ts
                    # 4. bias + noise
                    v = v + g.bias
                    if g.noise_sigma > 0.0:
                        v += g.noise_sigma * standard_normal_draw(g.seed, g.name, int(draws[i]))
                    draws[i] += 1
                    # 5. quantization
                    if g.quantization > 0.0:
                        v = g.quantization * np.round(v / g.quantization)
                    held[i] = v
                    valid[i] = True
            buffers.append(buf)

        for a in (filt, next_sample, out_time, held, draws):
            a.setflags(write=False)
        new = GaugeState(t0=state.t0, t=max(t, state.t), filt=filt, next_sample=next_sample,
                         buffer=tuple(buffers), out_time=out_time, held=held, draws=draws)
        return new, held.copy(), valid


init_state = GaugeBank.init_state
update = GaugeBank.update
