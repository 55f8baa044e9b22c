"""Wave-propagation checks of the scheme on one free wire: the discrete dispersion relation
(2.34), pulses, and the reflection coefficient of the boundaries against wavenumber.

These are the tools behind the verification tests and the reflection figure; they use the same
operators as the catenary models (``beam.beam_operators``), on a single wire without droppers.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import brentq

from .beam import beam_operators, layer_damping_profile
from .params import WireParams


class FreeWire:
    """One wire on ``nodes`` nodes, boundary 'abc' or 'pinned', time-stepped with (2.15)."""

    def __init__(
        self,
        wire: WireParams,
        v: float,
        dx: float,
        dt: float,
        nodes: int,
        boundary: str = "abc",
        layer: float = 30.0,
        sigma_max: float = 20.0,
    ):
        extra = None
        if boundary == "damping-layer":
            x = np.arange(nodes) * dx
            extra = layer_damping_profile(wire, x, x[-1], layer, sigma_max)
            boundary = "abc"
        self.ops = beam_operators(wire, v, dx, dt, nodes, boundary, extra)
        o = self.ops
        self._lu = lapack.dgttrf(o.a_lower, o.a_diag, o.a_upper)[:5]
        self.x = np.arange(nodes) * dx
        self.w = np.zeros(nodes)
        self.w_prev = np.zeros(nodes)
        self.boundary = boundary

    def set_initial(self, w0: np.ndarray, w_minus1: np.ndarray):
        self.w = np.array(w0, dtype=float)
        self.w_prev = np.array(w_minus1, dtype=float)

    def step(self, n: int = 1):
        o = self.ops
        for _ in range(n):
            r = o.B @ self.w + o.C @ self.w_prev
            if self.boundary == "pinned":
                r[0] = r[-1] = 0.0
            new = lapack.dgttrs(*self._lu, r)[0]
            self.w_prev, self.w = self.w, new
        return self.w


def dispersion_theta_t(
    wire: WireParams, v: float, dx: float, dt: float, theta_x: float, branch: int = +1
) -> float:
    """Solve the discrete dispersion relation (2.34) for theta_t = omega_t dt, damping neglected.

    ``branch`` +1 / -1 picks the root with phase velocity -omega_t/omega_x of that sign
    (+1: waves moving towards +x^). Returns theta_t in (-pi, pi).
    """
    rho = wire.mass_per_length
    r2 = (wire.tension / rho - v * v) * dt**2 / dx**2
    e = wire.bending_stiffness * dt**2 / (rho * dx**4)
    q = v * dt / (2 * dx)
    sx2 = np.sin(theta_x / 2) ** 2
    rhs_static = r2 * sx2 + e * (4 * sx2 - np.sin(theta_x) ** 2)

    def g(tt):
        return np.sin(tt / 2) ** 2 - rhs_static - q * np.sin(tt) * np.sin(theta_x)

    # phase velocity sign: -theta_t/theta_x; the root of the wanted sign lies in (0, pi) * -branch
    lo, hi = (1e-14, np.pi - 1e-9) if -branch * np.sign(theta_x) > 0 else (-np.pi + 1e-9, -1e-14)
    return brentq(g, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)


def gaussian_pulse(
    wire: WireParams,
    v: float,
    dx: float,
    dt: float,
    x: np.ndarray,
    x0: float,
    half_width: float,
    direction: int,
    amplitude: float = 1.0,
):
    """w^0 and w^{-1} of a Gaussian pulse moving towards +x^ (direction +1) or -x^ (-1) at the
    long-wave speed c - v (resp. c + v) of the moving frame."""
    c = wire.wave_speed
    speed = (c - v) if direction > 0 else -(c + v)

    def f(xx):
        return amplitude * np.exp(-(((xx - x0) / half_width) ** 2))

    return f(x), f(x + speed * dt)


def wave_packet(wire, v, dx, dt, nodes, n0, theta_x, width_nodes, direction):
    """A one-directional wave packet of carrier wavenumber theta_x = omega_x dx (radians per
    node): w^j_n = Re[env * exp(i (theta_x n + theta_t j))] at j = 0 and j = -1, with theta_t
    from (2.34) on the branch moving in ``direction``; the envelope moves at the group velocity.
    """
    tt = dispersion_theta_t(wire, v, dx, dt, theta_x, branch=direction)
    h = 1e-6
    tt2 = dispersion_theta_t(wire, v, dx, dt, theta_x + h, branch=direction)
    vg_nodes_per_step = -(tt2 - tt) / h  # group velocity in nodes per step
    n = np.arange(nodes)

    def w(j):
        env = np.exp(-(((n - n0 - vg_nodes_per_step * j) / width_nodes) ** 2))
        return np.real(env * np.exp(1j * (theta_x * n + tt * j)))

    return w(0), w(-1), vg_nodes_per_step


def reflection_coefficient(
    wire: WireParams,
    v: float,
    dx: float,
    dt: float,
    theta_x: float,
    side: str = "right",
    boundary: str = "abc",
    width_nodes: float = 25.0,
    nodes: int = 800,
) -> float:
    """Amplitude reflection coefficient of a boundary for a packet of wavenumber theta_x.

    A packet starts in the middle of a long free wire, travels to the ``side`` boundary and
    back; R = max|w| of what is left after the incident packet has gone / its initial max.
    """
    direction = +1 if side == "right" else -1
    n0 = nodes // 2
    w0, wm1, vg = wave_packet(wire, v, dx, dt, nodes, n0, theta_x, width_nodes, direction)
    fw = FreeWire(wire, v, dx, dt, nodes, boundary)
    fw.set_initial(w0, wm1)
    amp0 = np.abs(w0).max()
    # run until the incident packet is ~6 widths beyond the boundary: its reflection is then
    # ~6 widths inside, and a reflection from the far end would still be far away
    dist = (nodes - 1 - n0) if direction > 0 else n0
    steps = int((dist + 6 * width_nodes) / max(abs(vg), 1e-9))
    fw.step(steps)
    return float(np.abs(fw.w).max() / amp0)


def reflection_table(
    wire: WireParams,
    v: float,
    dx: float,
    dt: float,
    thetas,
    nodes: int = 600,
    width_nodes: float = 20.0,
) -> dict:
    """Reflection coefficients against wavenumber for both ends, absorbing and held."""
    out = {"theta": [float(t) for t in thetas]}
    for side in ("left", "right"):
        for boundary in ("abc", "pinned"):
            out[f"{side}_{boundary}"] = [
                reflection_coefficient(wire, v, dx, dt, th, side, boundary, width_nodes, nodes)
                for th in thetas
            ]
    return out
