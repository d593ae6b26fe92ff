"""Closed-form starts of the multi-lamp fit (docs/algorithms.md#multi-lamp).

* with an IMU: the lamp-centre (and beacon) rays ``R_imu K^-1 p`` intersected in the
  least-squares sense (:func:`start_imu`);
* without: P3P on the three point features spanning the largest image triangle
  (:func:`starts_p3p`, :func:`p3p`: Grunert 1841; Haralick et al., IJCV 13(3), 1994, section 2).
"""

from __future__ import annotations

import math

import numpy as np

from .._util import SolveError
from ..types import FloatArray
from .model import Model

_COLLINEAR_REL = 1e-3  # second singular value / first of the point features' world positions


class Inconsistent(SolveError):
    """The lamps cannot all be seen from one pose: a misidentified lamp, or a wrong IMU."""


def point_world(md: Model) -> tuple[FloatArray, FloatArray]:
    """World points and pixels of every point-like feature (ellipse centres approximately)."""
    X = [md.lamp_xyz[md.point_lamp] + md.point_offset, md.lamp_xyz[md.ellipse_lamp]]
    p = [md.point_px, md.ellipse_meas[:, :2]]
    return np.concatenate(X, axis=0), np.concatenate(p, axis=0)


def rays(md: Model, px: FloatArray) -> FloatArray:
    """Unit camera-frame rays ``K^-1 p`` of pixels ``px`` (N, 2)."""
    h = np.concatenate([px, np.ones((len(px), 1))], axis=1) @ md.K_inv.T
    return h / np.linalg.norm(h, axis=1, keepdims=True)


def collinear(X: FloatArray) -> bool:
    """Whether the points ``X`` (N, 3) lie on one line (or are fewer than three)."""
    if len(X) < 3:
        return True
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return bool(s[1] <= _COLLINEAR_REL * s[0])


def start_imu(md: Model, R: FloatArray) -> FloatArray:
    """Camera centre from the rays turned by ``R``: ``sum (I - d d^T) C = sum (I - d d^T) X``.

    Exact noise-free for two lamps; :class:`Inconsistent` when a lamp would be behind it.
    """
    X, px = point_world(md)
    d = rays(md, px) @ R.T  # world directions
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for Xi, di in zip(X, d, strict=True):
        Pm = np.eye(3) - np.outer(di, di)
        A += Pm
        b += Pm @ Xi
    if np.linalg.cond(A) > 1e10:
        raise SolveError("the lamps' rays are parallel: the position is undetermined")
    C = np.asarray(np.linalg.solve(A, b), dtype=np.float64)
    depth = np.sum((X - C) * d, axis=1)
    lamp_of = np.concatenate([md.point_lamp, md.ellipse_lamp])
    bad = [md.lamp_index[lamp_of[k]] for k in np.flatnonzero(depth <= 0)]
    if bad:
        raise Inconsistent(
            f"lamp {bad[0]} would be behind the camera for the given orientation "
            "(check the orientation and the lamp's identity)"
        )
    return C


def p3p(X: FloatArray, f: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
    """All camera poses ``(R_wc, C)`` seeing world points ``X`` (3, 3) along unit rays ``f``.

    Grunert's formulation: distances ``s_i`` along the rays, ``s2 = u s1``, ``s3 = v s1``; the
    two conics in ``(u, v)`` from the law of cosines share the ``u^2`` coefficient, their
    Sylvester resultant is a quartic in ``v``, and ``u`` follows linearly.
    """
    a2 = float(np.sum((X[1] - X[2]) ** 2))
    b2 = float(np.sum((X[0] - X[2]) ** 2))
    c2 = float(np.sum((X[0] - X[1]) ** 2))
    ca, cb, cg = float(f[1] @ f[2]), float(f[0] @ f[2]), float(f[0] @ f[1])
    if min(a2, b2, c2) < 1e-18:
        return []
    # coefficients in u (polynomials in v, highest power first)
    p_b1 = np.array([-2.0 * b2 * cg])
    p_c1 = np.array([-c2, 2.0 * c2 * cb, b2 - c2])
    p_b2 = np.array([-2.0 * b2 * ca, 0.0])
    p_c2 = np.array([b2 - a2, 2.0 * a2 * cb, -a2])
    dc = np.polysub(p_c2, p_c1)
    db = np.polysub(p_b2, p_b1)
    res = np.polysub(
        b2 * np.polymul(dc, dc),
        np.polymul(db, np.polysub(np.polymul(p_b1, p_c2), np.polymul(p_b2, p_c1))),
    )
    scale = np.max(np.abs(res))
    if not scale > 0:
        return []
    roots = np.roots(res / scale)
    out = []
    for vc in roots:
        # Near the danger cylinder two real roots merge, and noise turns them into a complex
        # pair: keep a nearly real pair's real part as a start (the refinement fixes it).
        near = abs(vc.imag) > 1e-6 * (1.0 + abs(vc.real))
        if near and abs(vc.imag) > 0.05 * abs(vc.real):
            continue
        v = float(vc.real)
        if v <= 0:
            continue
        den = np.polyval(p_b1, v) - np.polyval(p_b2, v)
        if abs(den) < 1e-15 * b2:
            continue
        u = (np.polyval(p_c2, v) - np.polyval(p_c1, v)) / den
        q = 1.0 + u * u - 2.0 * u * cg
        if u <= 0 or q <= 0:
            continue
        s1 = math.sqrt(c2 / q)
        s = np.array([s1, u * s1, v * s1])
        Y = s[:, None] * f
        # the third law of cosines must hold (the resultant may admit spurious roots)
        if abs(np.sum((Y[1] - Y[2]) ** 2) - a2) > (0.05 if near else 1e-6) * a2 + 1e-12:
            continue
        # absolute orientation X = R Y + C (Kabsch)
        Xm, Ym = X.mean(axis=0), Y.mean(axis=0)
        H = (Y - Ym).T @ (X - Xm)
        U, _, Vt = np.linalg.svd(H)
        dfix = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0)])
        Rw = Vt.T @ dfix @ U.T
        out.append((Rw, Xm - Rw @ Ym))
    return out


def starts_p3p(md: Model) -> list[tuple[FloatArray, FloatArray]]:
    """P3P poses ``(R_wc, C)`` of the three point features spanning the largest image triangle
    (their world points not collinear); empty when there is no such triple."""
    X, px = point_world(md)
    f = rays(md, px)
    xy = f[:, :2] / f[:, 2:3]
    n = len(X)
    best, best_area = None, 0.0
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                e1, e2 = xy[j] - xy[i], xy[k] - xy[i]
                a = 0.5 * abs(float(e1[0] * e2[1] - e1[1] * e2[0]))
                if a <= best_area:
                    continue
                g1, g2 = X[j] - X[i], X[k] - X[i]
                cx = g1[1] * g2[2] - g1[2] * g2[1]
                cy = g1[2] * g2[0] - g1[0] * g2[2]
                cz = g1[0] * g2[1] - g1[1] * g2[0]
                if cx * cx + cy * cy + cz * cz > 1e-18:
                    best, best_area = (i, j, k), a
    if best is None:
        return []
    t = list(best)
    return p3p(X[t], f[t])


def cylinder_margin(X: FloatArray, C: FloatArray) -> float:
    """Relative distance of ``C`` from the P3P danger cylinder of the points ``X`` (3, 3).

    The cylinder through the three points, its axis normal to their plane (Thompson 1966;
    Wolfe, Mathis, Sklair and Magee, IEEE PAMI 13(1), 1991): on it the P3P solutions merge and
    the pose is singular to first order. ``| rho - R_c | / R_c`` with ``R_c`` the circumradius
    and ``rho`` the camera's distance from the axis.
    """
    a, b = X[1] - X[0], X[2] - X[0]
    m = np.cross(a, b)
    mm = float(m @ m)
    if mm <= 0:
        return 0.0
    # circumcentre of the triangle (standard vector formula)
    ctr = X[0] + (np.cross(m, a) * float(b @ b) + np.cross(b, m) * float(a @ a)) / (2.0 * mm)
    Rc = float(np.linalg.norm(X[0] - ctr))
    d = C - ctr
    d = d - (float(d @ m) / mm) * m
    return abs(float(np.linalg.norm(d)) - Rc) / Rc
