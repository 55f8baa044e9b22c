"""Closed-form steady state of a moving point load on a tensioned, damped Euler-Bernoulli beam on
a Winkler foundation (Fryba, *Vibration of solids and structures under moving loads*, ch. 6).

The infinite beam (rho A, T, EI, viscous damping beta [N s/m^2], foundation k [N/m^2]) carries a
constant force P moving at speed v; w upward positive, P positive pushing up:

    rho A w_tt + beta w_t + EI w'''' - T w'' + k w = P delta(x - v t).

In the frame of the load, x = x_fixed - v t, the steady state w(x) obeys

    EI w'''' - T* w'' - beta v w' + k w = P delta(x),        T* = T - rho A v^2,

the equation of the code's moving frame (beam.py, eq. 2.4) without the time derivatives. With
w = e^{r x} the characteristic polynomial is EI r^4 - T* r^2 - beta v r + k. For EI > 0,
T* >= 0, k > 0 no root is imaginary (at r = i y the real part EI y^4 + T* y^2 + k > 0), so,
as at beta = 0 where the roots come in pairs +-r, two roots have Re r < 0 and two Re r > 0.
The solution that decays at both infinities is

    w(x) = sum_{Re r_i < 0} A_i e^{r_i x} (x > 0),  w(x) = sum_{Re r_i > 0} B_i e^{r_i x} (x < 0),

with the four conditions at the load: w, w' and w'' continuous, and EI [w''']_{0-}^{0+} = P
(integrating the equation across x = 0: only EI w'''' holds a delta). Roots must be distinct
(a double root, e.g. beta = 0 and T*^2 = 4 EI k, needs x e^{r x} terms, not handled).
The static limit (v = 0, T = 0) is Hetenyi's w = P b / (2k) e^{-b|x|} (cos bx + sin bx),
b = (k / 4EI)^(1/4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MovingLoadSolution:
    """w(x) = sum c_i e^{r_i x}: ``ahead`` (x > 0) and ``behind`` (x < 0) roots and coefficients."""

    r_ahead: np.ndarray
    c_ahead: np.ndarray
    r_behind: np.ndarray
    c_behind: np.ndarray

    def derivative(self, x: np.ndarray | float, order: int = 0) -> np.ndarray:
        """d^order w / dx^order at x (at x = 0 the limit from x > 0)."""
        x = np.asarray(x, dtype=float)
        ahead = np.sum(
            self.c_ahead * self.r_ahead**order * np.exp(np.multiply.outer(x, self.r_ahead)),
            axis=-1,
        )
        behind = np.sum(
            self.c_behind * self.r_behind**order * np.exp(np.multiply.outer(x, self.r_behind)),
            axis=-1,
        )
        return np.where(x >= 0.0, ahead, behind).real

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        return self.derivative(x, 0)


def moving_load_roots(
    ei: float, tension: float, mass_per_length: float, damping: float, foundation: float, v: float
) -> np.ndarray:
    """Roots of EI r^4 - (T - rho A v^2) r^2 - beta v r + k."""
    t_star = tension - mass_per_length * v * v
    return np.roots([ei, 0.0, -t_star, -damping * v, foundation])


def moving_load_solution(
    ei: float,
    tension: float,
    mass_per_length: float,
    damping: float,
    foundation: float,
    v: float,
    force: float,
) -> MovingLoadSolution:
    """The steady state of the module docstring for a force P = ``force`` [N] at speed ``v``."""
    if ei <= 0.0 or foundation <= 0.0:
        raise ValueError("the closed form needs EI > 0 and a foundation k > 0")
    if tension - mass_per_length * v * v < 0.0:
        raise ValueError("the closed form needs v at most the wave speed sqrt(T / rho A)")
    r = moving_load_roots(ei, tension, mass_per_length, damping, foundation, v)
    ahead, behind = r[r.real < 0.0], r[r.real > 0.0]
    if ahead.size != 2 or behind.size != 2:  # pragma: no cover - excluded above
        raise ValueError(f"roots {r} do not split two and two about the imaginary axis")
    # unknowns [A_1, A_2, B_1, B_2]; rows: jumps of w, w', w'', w''' (A side minus B side)
    M = np.array([np.concatenate([ahead**m, -(behind**m)]) for m in range(4)])
    rhs = np.array([0.0, 0.0, 0.0, force / ei], dtype=complex)
    c = np.linalg.solve(M, rhs)
    return MovingLoadSolution(ahead, c[:2], behind, c[2:])
