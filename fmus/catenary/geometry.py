"""The geometry record of a catenary model: what a picture of a run needs of the catenary, as
plain data, with the parts of the models' laws that read it.

A model gives its record with ``geometry()``: :class:`LineGeometry` for the LS (the whole line
in the fixed frame), :class:`DomainGeometry` for the SS (the domain moving with the pantograph;
on a described line it carries the line's own record as ``line_static``). A record is frozen
and holds numbers and numpy arrays only: the nodes, both wires at rest, the supports and steady
arms, every dropper (position, nodes and weights, stiffness, length, the stitch-wire node it
hangs from, static tension) and the stitch wires. :meth:`LineGeometry.save` writes it to an
``.npz`` file (a run's ``catenary_geometry.npz``, written once by the master from the model it
builds to validate the case) and :func:`load` reads it back without building a model: this
module imports numpy alone.

The laws here are the models' own (one definition, used by the models as they step and by the
pictures): where a node lies between two grid nodes (:func:`node_weights`), the SS's four
dropper weights, stiffness blend and series stiffness, the shift of the SS's pseudo-static part
(3.25)-(3.27), and each formulation's dropper tension (:meth:`LineGeometry.droppers_at`,
:meth:`DomainGeometry.droppers_at`: what the FMU's ``dropper[i].force`` reports, for every
dropper, from the wires' heights of a ``fields.csv`` row).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

#: the format of a saved record (:func:`load` refuses another)
VERSION = 1


def node_weights(x: np.ndarray | float, dx: float, nodes: int):
    """Left node index and membership ratio alpha (3.10) of positions x on a grid of ``nodes``.

    A position on the last node is assigned to the last interval with alpha = 1.
    """
    if isinstance(x, float | int):
        s = x / dx
        n = min(max(int(s // 1.0), 0), nodes - 2)
        return n, s - n
    sa = np.asarray(x, dtype=float) / dx
    na = np.floor(sa).astype(np.intp)
    np.minimum(na, nodes - 2, out=na)
    np.maximum(na, 0, out=na)
    return na, sa - na


def dropper_nodes(x, dx: float, nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The SS's four dropper weights (:func:`fmus.catenary.moving.dropper_weights`: nodes and
    weights, k x 4) and the droppers' membership ratios alpha (what :func:`dropper_stiffness`
    takes), from one :func:`node_weights`."""
    n, a = node_weights(np.asarray(x, dtype=float), dx, nodes)
    idx = n[:, None] + np.arange(-1, 3)
    np.clip(idx, 0, nodes - 1, out=idx)
    w = np.stack([(1.0 - a) * 0.25, (2.0 - a) * 0.25, (1.0 + a) * 0.25, a * 0.25], axis=-1)
    return idx, w, a


def weighted(values: np.ndarray, wt: np.ndarray) -> np.ndarray:
    """Row sums of values * wt over a dropper's nodes, in the kernel's order."""
    acc = values[:, 0] * wt[:, 0]
    for k in range(1, wt.shape[1]):
        acc += values[:, k] * wt[:, k]
    return acc


def four_weight_compliance(a: np.ndarray, c):
    """The point compliance [m/N] of points at membership ratios a read and loaded with the
    four weights of :func:`dropper_nodes`: c1 r1 + c2 r2 + c3 r3 with c = (c1, c2, c3) the
    wires' c_m = psi_m / T (:func:`fmus.catenary.moving.dropper_compliances`) and r_m the
    weights' autocorrelation at lag m (kernel ``_four_weight_compliance``, same operations)."""
    w0, w1, w2, w3 = (1.0 - a) * 0.25, (2.0 - a) * 0.25, (1.0 + a) * 0.25, a * 0.25
    return c[0] * (w0 * w1 + w1 * w2 + w2 * w3) + c[1] * (w0 * w2 + w1 * w3) + c[2] * (w0 * w3)


def dropper_stiffness(kb: np.ndarray, a: np.ndarray, c):
    """The stiffness kb of droppers at membership ratios a in series with the wires' point
    compliance (:func:`four_weight_compliance`; kernel ``_dropper_stiffness``, same
    operations), so a dropper's force is that of the wires' displacements at it, not of their
    interpolations."""
    return kb / (1.0 + kb * four_weight_compliance(a, c))


def blend(x_bd: np.ndarray, width: float) -> np.ndarray:
    """Dropper-stiffness blending (3.18): 0 at the boundary, 1 from ``width`` on."""
    s = np.minimum(np.maximum(np.asarray(x_bd) * (1.0 / width), 0.0), 1.0)
    return s - np.sin(2 * np.pi * s) * (1.0 / (2 * np.pi))


def fixed_dropper_tensions(u, z, n, a, top, k, l0, slack: bool) -> np.ndarray:
    """The LS's dropper law: every dropper's tension k (separation - l0) [N] for both wires
    ``u`` = [carrier | contact] on the nodes and the stitch-wire nodes' heights ``z``; a
    dropper's separation is read between its nodes ``n``, ``n + 1`` at ratio ``a`` on both
    wires, or from the stitch-wire node ``top`` it hangs from (-1: the carrier wire);
    ``slack``: no compression."""
    N = u.size // 2
    dw = (1 - a) * (u[n] - u[N + n]) + a * (u[n + 1] - u[N + n + 1])
    on = top >= 0
    if np.any(on):  # hanging from a stitch wire's node
        no, ao = n[on], a[on]
        dw[on] = z[top[on]] - ((1 - ao) * u[N + no] + ao * u[N + no + 1])
    f = k * (dw - l0)
    return np.maximum(f, 0.0) if slack else f


def _stitch_wires(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first and last node of each stitch wire (k x 2), its left and right clamp (k x 2) [m])
    from the nodes' clamps (NaN where the neighbour is a node)."""
    nodes, clamps = [], []
    for q0 in np.flatnonzero(~np.isnan(left)):
        q1 = int(np.flatnonzero(~np.isnan(right[q0:]))[0]) + int(q0)
        nodes.append((int(q0), q1))
        clamps.append((float(left[q0]), float(right[q1])))
    return (np.array(nodes, dtype=np.intp).reshape(-1, 2),
            np.array(clamps, dtype=float).reshape(-1, 2))  # fmt: skip


@dataclass(frozen=True, eq=False)
class LineGeometry:
    """The line in the fixed frame (the LS; on a described line also the SS's pseudo-static
    part, :func:`fmus.catenary.fixed.line_static`). ``x``: the nodes [m] from the first
    support; ``static_u``: both wires at rest on them [carrier | contact] [m]; ``supports``:
    their positions [m] (empty: endless, every ``span`` from 0); ``steady_arms``: the supports
    with one [m]. Per dropper: ``dropper_x`` [m], ``dropper_node``/``dropper_weight`` (the
    nodes n, n + 1 around it and its ratio alpha), ``dropper_stiffness`` [N/m] and
    ``dropper_length`` [m] (its law, :func:`fixed_dropper_tensions`), ``dropper_top`` the
    stitch-wire node it hangs from (-1: the carrier wire), ``dropper_static`` its tension at
    rest [N] (negative: slack at rest); ``slack``: droppers go slack. Stitch wires:
    ``stitch_x``/``stitch_z`` their nodes' positions and heights at rest [m],
    ``stitch_nodes`` each wire's first and last node, ``stitch_clamps`` its clamps on the
    carrier wire [m]."""

    formulation: str
    dx: float
    dt: float
    span: float
    x: np.ndarray
    static_u: np.ndarray
    supports: np.ndarray
    steady_arms: np.ndarray
    dropper_x: np.ndarray
    dropper_node: np.ndarray
    dropper_weight: np.ndarray
    dropper_stiffness: np.ndarray
    dropper_length: np.ndarray
    dropper_top: np.ndarray
    dropper_static: np.ndarray
    slack: bool
    stitch_x: np.ndarray
    stitch_z: np.ndarray
    stitch_nodes: np.ndarray
    stitch_clamps: np.ndarray

    @classmethod
    def of(cls, formulation, dx, dt, span, x, static_u, supports, steady_arms, droppers,
           slack, stitch_x, stitch_z, clamp_left, clamp_right) -> LineGeometry:  # fmt: skip
        """The record of a line model's arrays: ``droppers`` = (x, n, alpha, stiffness,
        length, top node); the stitch wires from their nodes' clamps (NaN: a node)."""
        xd, n, a, k, l0, top = (np.array(d) for d in droppers)
        nodes, clamps = _stitch_wires(np.asarray(clamp_left), np.asarray(clamp_right))
        return cls(
            formulation=formulation, dx=float(dx), dt=float(dt), span=float(span),
            x=np.array(x, dtype=float), static_u=np.array(static_u, dtype=float),
            supports=np.array(supports, dtype=float),
            steady_arms=np.array(steady_arms, dtype=float), dropper_x=xd, dropper_node=n,
            dropper_weight=a, dropper_stiffness=k, dropper_length=l0, dropper_top=top,
            dropper_static=fixed_dropper_tensions(static_u, stitch_z, n, a, top, k, l0, False),
            slack=bool(slack), stitch_x=np.array(stitch_x, dtype=float),
            stitch_z=np.array(stitch_z, dtype=float), stitch_nodes=nodes, stitch_clamps=clamps,
        )  # fmt: skip

    @property
    def N(self) -> int:
        """Nodes a wire."""
        return int(self.x.size)

    @property
    def stitches(self) -> list[tuple[int, int, float, float]]:
        """Each stitch wire's (first node, last node, left clamp, right clamp) [m]."""
        return [(int(q[0]), int(q[1]), float(c[0]), float(c[1]))
                for q, c in zip(self.stitch_nodes, self.stitch_clamps, strict=True)]  # fmt: skip

    def offset(self, j: int) -> float:
        """Where the nodes are on the line at step j [m]: the fixed frame's 0."""
        return 0.0

    def static(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Both wires at rest on the nodes (at every step) [m]."""
        return self.static_u[: self.N], self.static_u[self.N :]

    def droppers_at(self, j: int, carrier, contact, stitch=None):
        """(x [m], tension [N]) of every dropper of the line for the wires' heights
        ``carrier``, ``contact`` on the nodes and the stitch-wire nodes' ``stitch`` (a
        ``fields`` row; None: at rest; ``j`` is not needed in the fixed frame), as the LS's
        ``dropper_forces`` computes them."""
        u = np.concatenate([np.asarray(carrier, dtype=float), np.asarray(contact, dtype=float)])
        z = self.stitch_z if stitch is None else np.asarray(stitch, dtype=float)
        return self.dropper_x.copy(), fixed_dropper_tensions(
            u, z, self.dropper_node, self.dropper_weight, self.dropper_top,
            self.dropper_stiffness, self.dropper_length, self.slack,
        )  # fmt: skip

    def stitch_polyline(self, x, carrier, stitch=None) -> tuple[np.ndarray, np.ndarray]:
        """The stitch wires whose clamps are inside [x[0], x[-1]] as one polyline (clamp,
        nodes, clamp; NaN between wires): line positions and heights [m], the clamps on the
        ``carrier`` wire's heights at the nodes ``x``, the nodes at ``stitch`` (None: at
        rest). Empty without stitch wires."""
        z = self.stitch_z if stitch is None else np.asarray(stitch, dtype=float)
        xs: list[float] = []
        zs: list[float] = []
        for q0, q1, xl, xr in self.stitches:
            if xl < x[0] or xr > x[-1]:
                continue
            xs += [xl, *self.stitch_x[q0 : q1 + 1], xr, math.nan]
            zs += [float(np.interp(xl, x, carrier)), *z[q0 : q1 + 1],
                   float(np.interp(xr, x, carrier)), math.nan]  # fmt: skip
        return np.array(xs, dtype=float), np.array(zs, dtype=float)

    def static_tension_max(self) -> float:
        """The largest static dropper tension [N]."""
        return float(np.max(self.dropper_static))

    def save(self, path: Path) -> Path:
        """The record as an ``.npz`` file at ``path`` (read back by :func:`load`)."""
        path = Path(path)
        with path.open("wb") as f:
            np.savez(f, kind=type(self).__name__, version=VERSION, **_flat(self))
        return path


@dataclass(frozen=True, eq=False)
class DomainGeometry:
    """The SS's domain, moving with the pantograph (x^ = xi - s(j), s(j) = ``start_offset`` +
    ``speed`` t): ``x`` its nodes [m] (0 to ``length``), ``xp`` the pantograph in it [m].
    ``static_shifted`` both wires' pseudo-static part, E[:, i] = W(i - 1) (the periodic span
    solution repeated, or the whole line's with one node beyond either end), shifted by
    :meth:`shift` (``period``: the span on the periodic line, 0 on a described one; a shift
    of ``nodes_per_span`` nodes wraps). Droppers: the candidates' line positions
    ``dropper_xi``, ``dropper_id`` the index of each in ``dropper_static`` (tension at rest
    [N]) and ``dropper_top`` (the stitch-wire node it hangs from, -1: the carrier wire); the
    law's ``kd`` [N/m], ``blend_width`` [m], the wires' compliance terms ``dropper_c`` and
    those of the contact wire alone ``dropper_cw`` (:func:`dropper_stiffness`), ``slack``.
    ``line_static``: a described line's :class:`LineGeometry` (its supports, droppers and
    stitch wires), else None; ``supports``/``steady_arms`` as in :class:`LineGeometry`."""

    formulation: str
    dx: float
    dt: float
    span: float
    x: np.ndarray
    length: float
    xp: float
    speed: float
    start_offset: float
    period: float
    nodes_per_span: int
    static_shifted: np.ndarray
    supports: np.ndarray
    steady_arms: np.ndarray
    dropper_xi: np.ndarray
    dropper_id: np.ndarray
    dropper_static: np.ndarray
    dropper_top: np.ndarray
    kd: float
    blend_width: float
    dropper_c: np.ndarray
    dropper_cw: np.ndarray
    slack: bool
    line_static: LineGeometry | None

    @property
    def N(self) -> int:
        """Nodes a wire."""
        return int(self.x.size)

    @property
    def stitches(self) -> list[tuple[int, int, float, float]]:
        """The line's stitch wires (:attr:`LineGeometry.stitches`; none on the periodic line)."""
        return [] if self.line_static is None else self.line_static.stitches

    def offset(self, j: int) -> float:
        """The distance s the catenary has travelled through the domain at step j [m]: the
        domain's nodes are at line positions x + s."""
        return self.start_offset + self.speed * j * self.dt

    def sigma(self, j: int) -> float:
        """Where the candidates are measured from: s modulo the span on the periodic line,
        s itself on a described line."""
        s = self.offset(j)
        return s % self.period if self.period > 0.0 else s

    def shift(self, j: int) -> tuple[int, float]:
        """Whole nodes k and fraction mu of the static solution's shift at step j (3.25)."""
        q = self.sigma(j) / self.dx
        k = int(math.floor(q))
        mu = q - k
        if self.period > 0.0 and k >= self.nodes_per_span:  # round-off at a whole span
            k -= self.nodes_per_span
        return k, mu

    def static(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """w0 of both wires on the domain nodes at step j (3.25)-(3.27)."""
        k, mu = self.shift(j)
        c_m, c_0, c_p = 0.5 * mu * (mu - 1.0), 1.0 - mu * mu, 0.5 * mu * (mu + 1.0)
        N = self.N
        E = self.static_shifted
        w0 = c_m * E[:, k : k + N] + c_0 * E[:, k + 1 : k + 1 + N] + c_p * E[:, k + 2 : k + 2 + N]
        return w0[0], w0[1]

    def active_droppers(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(x^ [m], index into ``dropper_static``) of the droppers inside the domain at step
        j."""
        sig = self.sigma(j)
        lo, hi = np.searchsorted(self.dropper_xi, [sig, sig + self.length], side="left")
        x = self.dropper_xi[lo : hi + 1] - sig  # the candidates around the window
        act = (x >= 0.0) & (x <= self.length)
        return x[act], self.dropper_id[lo : hi + 1][act]

    def dynamic_tension(self, x, top, U, st_z) -> np.ndarray:
        """The dynamic part of the tension [N] of droppers at x^ (inside the domain; ``top``:
        the stitch-wire node each hangs from, -1: the carrier wire) for the dynamic wires
        ``U`` = [carrier | contact] and stitch-wire coordinates ``st_z``."""
        N = self.N
        idx, wt, a = dropper_nodes(x, self.dx, N)
        dw = weighted(U[idx] - U[N + idx], wt)
        kb = self.kd * blend(self.length - x, self.blend_width)
        k = dropper_stiffness(kb, a, self.dropper_c)
        on = top >= 0  # hanging from a stitch wire's node
        if np.any(on):
            dw[on] = st_z[top[on]] - weighted(U[N + idx[on]], wt[on])
            k[on] = dropper_stiffness(kb[on], a[on], self.dropper_cw)
        return k * dw

    def droppers_at(self, j: int, carrier, contact, stitch=None):
        """(x^ [m], tension [N]) of every dropper inside the domain at step j for the wires'
        heights ``carrier``, ``contact`` on the domain's nodes and the stitch-wire nodes'
        ``stitch`` (a ``fields`` row of step j; None: at rest): static + dynamic tension as
        the SS's ``dropper_forces`` computes it (negative: slack; where droppers go slack,
        0)."""
        x, ids = self.active_droppers(j)
        w0c, w0w = self.static(j)
        U = np.concatenate([np.asarray(carrier) - w0c, np.asarray(contact) - w0w])
        top = self.dropper_top[ids]
        line = self.line_static
        z = np.zeros(0 if line is None else line.stitch_x.size)
        if stitch is not None and z.size:
            z = np.asarray(stitch, dtype=float) - line.stitch_z  # type: ignore[union-attr]
        forces = self.dropper_static[ids] + self.dynamic_tension(x, top, U, z)
        return x, np.maximum(forces, 0.0) if self.slack else forces

    def stitch_polyline(self, x, carrier, stitch=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`LineGeometry.stitch_polyline` of the line (``x``: line positions)."""
        if self.line_static is None:
            return np.zeros(0), np.zeros(0)
        return self.line_static.stitch_polyline(x, carrier, stitch)

    def static_tension_max(self) -> float:
        """The largest static dropper tension [N]."""
        return float(np.max(self.dropper_static))

    save = LineGeometry.save


Geometry = LineGeometry | DomainGeometry
_KINDS = {cls.__name__: cls for cls in (LineGeometry, DomainGeometry)}


def _flat(record, prefix: str = "") -> dict:
    """The record's fields as npz entries (a nested record's under ``name.``)."""
    out: dict = {}
    for f in fields(record):
        value = getattr(record, f.name)
        if isinstance(value, LineGeometry):
            out.update(_flat(value, f"{prefix}{f.name}."))
        elif value is not None:
            out[prefix + f.name] = value
    return out


def _build(cls, data: dict, prefix: str = ""):
    values = {}
    for f in fields(cls):
        key = prefix + f.name
        if f.name == "line_static":
            nested = any(k.startswith(key + ".") for k in data)
            values[f.name] = _build(LineGeometry, data, key + ".") if nested else None
        else:
            value = data[key]
            values[f.name] = value.item() if value.ndim == 0 else value
    return cls(**values)


def load(path: Path) -> Geometry:
    """The record saved at ``path`` (:meth:`LineGeometry.save`); ValueError where the file
    is not one."""
    import zipfile

    try:
        with np.load(Path(path), allow_pickle=False) as npz:
            data = dict(npz.items())
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as err:  # empty, cut, not an npz
        raise ValueError(
            f"{path} is not a catenary geometry record (a .npz file): {err}; run the case again"
        ) from None
    kind = str(data.pop("kind", ""))
    version = int(data.pop("version", -1))
    if kind not in _KINDS or version != VERSION:
        raise ValueError(
            f"{path} is not a catenary geometry record of version {VERSION} (kind {kind!r}, "
            f"version {version})"
        )
    try:
        return _build(_KINDS[kind], data)
    except KeyError as err:
        raise ValueError(f"{path}: the geometry record lacks {err}") from None
