"""Atmospheric disturbances: discrete 1-cosine gust and Dryden vertical turbulence.

Both are frozen fields convected with the flow (Taylor's hypothesis): the gust is
fixed in the air and the vehicle flies through it at speed U.  A station whose
forward (body y, toward the leading edge, paper Fig. 1) coordinate is y_station
sits at air-fixed coordinate x = U t + y_station, so forward stations meet the
gust first.  Velocities are vertical (inertial "up" positive, i.e. an upward air
velocity that raises the angle of attack): subtract the gust velocity, resolved
in the a0 frame, from the airfoil's inertial velocity before Eq. 13, and add its
rate to the Peters input w_dot.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla


@dataclass(frozen=True)
class OneMinusCosine:
    """Discrete gust w(x) = A/2 (1 - cos(2 pi (x - x0)/L)) for x0 <= x <= x0 + L, else 0.

    amplitude A (m/s, peak at x0 + L/2), length L (m, the full gust length, i.e.
    twice the "gust gradient" H of CS-25.341), start_x x0 (m): air-fixed position
    of the gust front, i.e. its distance ahead of the body origin at t = 0.
    """

    amplitude: float
    length: float
    start_x: float = 0.0

    def __post_init__(self):
        if not self.length > 0:
            raise ValueError("gust length must be positive")

    def shape(self, x):
        """w(x) in the air-fixed coordinate x."""
        xi = (np.asarray(x, dtype=float) - self.start_x) / self.length
        inside = (xi >= 0.0) & (xi <= 1.0)
        return np.where(inside, 0.5 * self.amplitude * (1.0 - np.cos(2.0 * np.pi * xi)), 0.0)

    def shape_slope(self, x):
        """dw/dx."""
        xi = (np.asarray(x, dtype=float) - self.start_x) / self.length
        inside = (xi >= 0.0) & (xi <= 1.0)
        return np.where(inside, np.pi * self.amplitude / self.length * np.sin(2.0 * np.pi * xi), 0.0)

    def velocity(self, t, y_station, U):
        """Gust velocity at time t at a station y_station (m, forward) of a vehicle flying at U (m/s)."""
        return self.shape(np.asarray(U) * np.asarray(t) + np.asarray(y_station))

    def rate(self, t, y_station, U):
        """d/dt of velocity() at constant U: U dw/dx (input to the Peters w_dot)."""
        return np.asarray(U) * self.shape_slope(np.asarray(U) * np.asarray(t) + np.asarray(y_station))


@dataclass
class DrydenTurbulence:
    """Dryden vertical gust w(t) (MIL-F-8785C / MIL-HDBK-1797 form), seeded and reproducible.

    Target one-sided PSD in circular frequency omega (integral over [0, inf) = sigma^2):
        Phi_w(omega) = sigma^2 tau/pi (1 + 3 (tau omega)^2) / (1 + (tau omega)^2)^2,  tau = L/U.
    Shaping filter driven by unit white noise xi (E[xi(t) xi(t')] = delta(t - t')):
        G(s) = sigma sqrt(tau) (1 + sqrt(3) tau s) / (1 + tau s)^2,  so |G|^2 / pi = Phi_w.
    It is discretised EXACTLY at step dt (x_{k+1} = Phi x_k + q_k, q_k ~ N(0, Qd),
    Qd by Van Loan's matrix exponential) and started from the stationary covariance,
    so every sample has variance sigma^2 and the sample autocorrelation equals the
    continuous one at lags k dt, for any dt (no small-dt assumption).
    The sequence is a pure function of (sigma, length_scale, seed, dt, U, t_start):
    numpy Generator(seed) draws the initial state then one 2-vector per step.
    velocity(t) interpolates linearly between samples; samples exist from t_start
    (set it to min(y_station)/U, or lower, for stations behind the body origin).
    """

    sigma: float
    length_scale: float
    seed: int
    dt: float
    U: float
    t_start: float = 0.0
    _cache: np.ndarray = field(default=None, init=False, repr=False, compare=False)
    _rng: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        if not (self.sigma >= 0 and self.length_scale > 0 and self.dt > 0 and self.U > 0):
            raise ValueError("need sigma >= 0, length_scale > 0, dt > 0, U > 0")
        tau = self.length_scale / self.U
        self.tau = tau
        # controllable canonical form of G(s) = (K/tau^2)(1 + sqrt3 tau s)/(s^2 + 2 s/tau + 1/tau^2)
        K = self.sigma * np.sqrt(tau)
        self.A = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
        self.B = np.array([0.0, 1.0])
        self.C = K / tau ** 2 * np.array([1.0, np.sqrt(3.0) * tau])
        self.Phi, self.Qd = _exact_discretisation(self.A, self.B, self.dt)
        # stationary covariance: A P + P A^T + B B^T = 0
        self.P = sla.solve_continuous_lyapunov(self.A, -np.outer(self.B, self.B))
        self._LQ = _psd_factor(self.Qd)
        self._LP = _psd_factor(self.P)

    # ---- pure state-space interface -------------------------------------------------
    def output(self, x):
        """w = C x for state(s) x (..., 2)."""
        return np.asarray(x) @ self.C

    def step(self, x, noise):
        """x_{k+1} = Phi x_k + L_Q noise, noise ~ N(0, I_2); pure."""
        return np.asarray(x) @ self.Phi.T + np.asarray(noise) @ self._LQ.T

    def psd(self, omega):
        """Target one-sided Dryden PSD Phi_w(omega) (m^2/s^2 per rad/s)."""
        to = self.tau * np.asarray(omega, dtype=float)
        return self.sigma ** 2 * self.tau / np.pi * (1.0 + 3.0 * to ** 2) / (1.0 + to ** 2) ** 2

    def autocovariance(self, lag):
        """Exact E[w(t) w(t + lag)] = C e^{A |lag|} P C^T of the continuous process."""
        lags = np.atleast_1d(np.abs(np.asarray(lag, dtype=float)))
        out = np.array([self.C @ sla.expm(self.A * s) @ self.P @ self.C for s in lags])
        return out if np.ndim(lag) else float(out[0])

    # ---- seeded sequence ---------------------------------------------------------------
    def sample(self, n_steps: int):
        """w at t_start + k dt, k = 0..n_steps-1; same seed, same numbers."""
        self._extend(int(n_steps))
        return self._cache[: int(n_steps)].copy()

    def velocity(self, t, y_station=0.0):
        """w at the station y_station (m, forward) at time t: frozen field, time t + y_station/U."""
        s = (np.asarray(t, dtype=float) + np.asarray(y_station, dtype=float) / self.U - self.t_start) / self.dt
        if np.any(s < 0):
            raise ValueError("requested time before t_start; lower t_start")
        kmax = int(np.floor(np.max(s))) + 2
        if self._cache is None or kmax > self._cache.size:
            # grow geometrically: velocity() is called once per time step
            self._extend(max(kmax, 2 * (0 if self._cache is None else self._cache.size), 1024))
        k = np.floor(s).astype(int)
        f = s - k
        return (1.0 - f) * self._cache[k] + f * self._cache[k + 1]

    def _extend(self, n):
        # Lazily grown but deterministic: the generator is consumed strictly in
        # order and the filter state is carried between chunks, so sample k never
        # depends on how many samples were requested before.
        if self._cache is None:
            from scipy.signal import ss2tf  # only turbulent runs pay for scipy.signal (about 0.5 s to import)

            self._rng = np.random.Generator(np.random.PCG64(self.seed))
            x0 = self._rng.standard_normal(2) @ self._LP.T
            # the recursion runs as two IIR filters (one per state input) for
            # speed; x0 enters as the input one step before sample 0
            self._tf = [ss2tf(self.Phi, np.eye(2), self.C[None, :], np.zeros((1, 2)), input=i) for i in (0, 1)]
            self._zi = [np.zeros(2), np.zeros(2)]
            self._cache = np.empty(0)
            self._filter(x0[None, :])  # output y_{-1} = 0 is discarded
            self._cache = np.empty(0)
        if n <= self._cache.size:
            return
        m = n - self._cache.size
        q = self._rng.standard_normal((m, 2)) @ self._LQ.T
        self._filter(q)

    def _filter(self, u):
        from scipy.signal import lfilter

        y = np.zeros(u.shape[0])
        for i, (num, den) in enumerate(self._tf):
            yi, self._zi[i] = lfilter(num[0], den, u[:, i], zi=self._zi[i])
            y += yi
        self._cache = np.concatenate([self._cache, y])


def _exact_discretisation(A, B, dt):
    """Van Loan: Phi = e^{A dt}, Qd = int_0^dt e^{A s} B B^T e^{A^T s} ds."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = np.outer(B, B)
    M[n:, n:] = A.T
    E = sla.expm(M * dt)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


def _psd_factor(Q):
    """L with L L^T = Q for a symmetric positive semi-definite Q (eigen-factor: Qd is
    nearly singular for dt << tau, where Cholesky can fail)."""
    w, V = np.linalg.eigh(0.5 * (Q + Q.T))
    return V * np.sqrt(np.clip(w, 0.0, None))
