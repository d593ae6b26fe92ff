"""``conic-pose``: the project's exact single-lamp pose from the lamp's projected conic.

docs/algorithms.md#conic-pose. A circular lamp of radius ``rho`` seen by a pinhole camera projects
to the conic ``p^T M p = 0``; back-projected, ``Q = K^T M K`` is the cone of rays through the rim.
For a disc with unit normal ``n`` and centre ``P`` (camera frame) at plane offset ``h = n . P``, the
cone is, up to scale (see :func:`server.positioning.projection.disc_cone`),

``Q ~ h^2 I - h (n P^T + P n^T) + (|P|^2 - rho^2) n n^T``.

**Known normal** (IMU): ``n = R_wc^T n_world`` needs only the IMU's roll and pitch for a ceiling
lamp. In an orthonormal basis ``(e1, e2, n)`` write ``q_ij`` for ``Q``'s entries; then
``q = (q_11 + q_22) / 2`` is the ``h^2`` block, the centre is
``P = h (n - (q_13 e1 + q_23 e2) / q)`` and ``h^2 = rho^2 / ((q_13^2 + q_23^2) / q^2 - q_33 / q)``,
with ``h < 0`` (the emitting side faces the camera). That closed form is exact but subtracts two
nearly equal terms for a small, off-axis lamp (noise in the outline's eccentricity is amplified
by ``(offset / radius)^2``), so the solver uses the equivalent, well-conditioned form: rotate the
cone to a virtual camera facing the disc, where the outline is a circle whose centre is the
projected disc centre and whose mean radius gives the distance (:func:`_centre_known_normal`).
Exact for any tilt: no mean-axis or ellipse-centre approximation (compare :mod:`.cheng`).
``C = L - R_wc P``.

**Heading from the beacon** (fused): the beacon's ray meets the lamp plane at ``X_b``; the
camera-frame vector ``X_b - P`` must be the world offset ``b`` rotated by ``R_wc^T``, which fixes
the yaw exactly (the IMU's magnetometer-based yaw, sigma ~ 2 deg, is the worst input of the
others). The IMU keeps roll and pitch, which the conic determines poorly for a small lamp. This
needs a horizontal lamp: for a wall lamp the camera-frame normal turns with the yaw and the
beacon turns with it, so any yaw is consistent; the IMU yaw is kept (flag
``beacon-yaw-unavailable``).

**No IMU** (6-DoF): the cone's eigen-decomposition ``l1 >= l2 > 0 > l3`` gives the two
classic circle-pose normals ``n = sqrt((l1 - l2) / (l1 - l3)) e1 +- sqrt((l2 - l3) / (l1 - l3))
e3`` (the circular sections of the cone); the beacon picks the one on which it lands at its
surveyed distance from the centre, and then fixes the rotation about the normal (TRIAD on the
normal and the beacon direction). Exact noise-free; with noise the tilt from a near-circular
ellipse is poorly conditioned (decimetres at 1.5 m for 0.5 px outline noise) and the linearised
covariance understates it (flag ``orientation-from-outline``), so prefer the IMU variant when an
orientation is available.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._util import SolveError, beacon_offset3, positive, rotation, unit3, vec2, vec3
from .rotations import heading_from_R, perturb_world, rot_z, tilt_matrix
from .types import CameraIntrinsics, Ellipse, InputSigmas, Lamp, Observation, PoseEstimate
from .uncertainty import Solved, with_covariance

ALGORITHM = "conic-pose"

Vec = tuple[float, float, float]


def _cone(
    cu: float, cv: float, major: float, minor: float, ang: float, cam: tuple[float, ...]
) -> tuple[float, ...]:
    """``Q = K^T M K`` as 6 scalars (q00, q01, q02, q11, q12, q22), scaled to unit size."""
    fx, fy, cx, cy = cam
    a, b = 0.5 * major, 0.5 * minor
    c, s = math.cos(ang), math.sin(ang)
    ia, ib = 1.0 / (a * a), 1.0 / (b * b)
    A = c * c * ia + s * s * ib
    B = c * s * (ia - ib)
    C = s * s * ia + c * c * ib
    # conic centred at (cu, cv): translate the pixel origin to the principal point first
    du, dv = cu - cx, cv - cy
    D = -(A * du + B * dv)
    E = -(B * du + C * dv)
    F = A * du * du + 2 * B * du * dv + C * dv * dv - 1.0
    # K^T M K with the principal point at the origin: K = diag(fx, fy, 1)
    q = (fx * fx * A, fx * fy * B, fx * D, fy * fy * C, fy * E, F)
    sc = 1.0 / max(abs(x) for x in q)
    return tuple(x * sc for x in q)


def _qmul(Q: tuple[float, ...], x: Vec) -> Vec:
    q00, q01, q02, q11, q12, q22 = Q
    return (
        q00 * x[0] + q01 * x[1] + q02 * x[2],
        q01 * x[0] + q11 * x[1] + q12 * x[2],
        q02 * x[0] + q12 * x[1] + q22 * x[2],
    )


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _basis(n: Vec) -> tuple[Vec, Vec]:
    # any orthonormal pair perpendicular to n
    hx = (1.0, 0.0, 0.0) if abs(n[0]) < 0.8 else (0.0, 1.0, 0.0)
    e1 = _cross(n, hx)
    k = 1.0 / math.sqrt(_dot(e1, e1))
    e1 = (e1[0] * k, e1[1] * k, e1[2] * k)
    return e1, _cross(n, e1)


def _centre_known_normal(Q: tuple[float, ...], n: Vec, rho: float) -> tuple[Vec, float, float]:
    """Disc centre ``P`` (camera frame), ``h = n . P`` and the outline's residual eccentricity.

    Rotate the cone into a virtual camera looking along ``-n`` (facing the disc): there the
    disc is parallel to the image plane and its outline an exact circle, centre ``c`` and radius
    ``r`` in normalised coordinates, so ``P_v = (rho / r) (c_x, c_y, 1)``. The radius is the mean
    of the rotated conic's semi-axes, which keeps the estimate well conditioned when the outline
    is noisy (the closed form in the module docstring subtracts two nearly equal terms).
    """
    zv = (-n[0], -n[1], -n[2])
    xv, yv = _basis(zv)
    Qx, Qy, Qz = _qmul(Q, xv), _qmul(Q, yv), _qmul(Q, zv)
    A, B, C = _dot(xv, Qx), _dot(xv, Qy), _dot(yv, Qy)
    D, E, F = _dot(xv, Qz), _dot(yv, Qz), _dot(zv, Qz)
    det = A * C - B * B
    if not det > 0:
        raise SolveError("lamp outline is inconsistent with the orientation")
    if A < 0:
        A, B, C, D, E, F = -A, -B, -C, -D, -E, -F
    cx = (B * E - C * D) / det
    cy = (B * D - A * E) / det
    F0 = F + D * cx + E * cy
    if not F0 < 0:
        raise SolveError("lamp outline is inconsistent with the orientation")
    half, dd = 0.5 * (A + C), math.hypot(0.5 * (A - C), B)
    a = math.sqrt(-F0 / (half - dd))
    b = math.sqrt(-F0 / (half + dd))
    zc = 2.0 * rho / (a + b)  # distance along -n: the disc is fronto-parallel here
    P = (
        zc * (cx * xv[0] + cy * yv[0] + zv[0]),
        zc * (cx * xv[1] + cy * yv[1] + zv[1]),
        zc * (cx * xv[2] + cy * yv[2] + zv[2]),
    )
    if not P[2] > 0:
        raise SolveError("lamp would be behind the camera for this orientation")
    return P, -zc, (a - b) / (a + b)


def _beacon_in_plane(bu: float, bv: float, cam: tuple[float, ...], n: Vec, h: float) -> Vec:
    fx, fy, cx, cy = cam
    r = ((bu - cx) / fx, (bv - cy) / fy, 1.0)
    nr = _dot(n, r)
    if abs(nr) < 1e-12 or h / nr <= 0:
        raise SolveError("beacon ray does not meet the lamp plane in front of the camera")
    t = h / nr
    return (t * r[0], t * r[1], t * r[2])


def _mat(R: np.ndarray | tuple[float, ...]) -> tuple[float, ...]:
    return tuple(np.asarray(R, dtype=float).ravel().tolist())


def _apply(R: tuple[float, ...], x: Vec) -> Vec:
    return (
        R[0] * x[0] + R[1] * x[1] + R[2] * x[2],
        R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
        R[6] * x[0] + R[7] * x[1] + R[8] * x[2],
    )


def _apply_T(R: tuple[float, ...], x: Vec) -> Vec:
    return (
        R[0] * x[0] + R[3] * x[1] + R[6] * x[2],
        R[1] * x[0] + R[4] * x[1] + R[7] * x[2],
        R[2] * x[0] + R[5] * x[1] + R[8] * x[2],
    )


def _solve_imu(
    Q: tuple[float, ...],
    Rm: np.ndarray,
    n_w: Vec,
    rho: float,
    L: Vec,
    beacon: tuple[float, float] | None,
    b_w: Vec | None,
    cam: tuple[float, ...],
) -> tuple[Vec, float, np.ndarray, dict[str, float], bool]:
    """Known-normal solve; yaw from the beacon when given. Returns C, heading, R, diag, used."""
    R = _mat(Rm)
    n_c = _apply_T(R, n_w)
    P, h, resid = _centre_known_normal(Q, n_c, rho)
    diag = {"conic_normal_residual": resid, "range_m": math.sqrt(_dot(P, P))}
    used_beacon = False
    # Only a horizontal lamp lets the beacon fix the yaw: its camera-frame normal depends on the
    # IMU's roll and pitch alone. For a wall lamp the normal turns with the yaw, and every yaw is
    # then consistent with the beacon (it turns along with the lamp plane); only the outline's
    # shape would tell, as in the 6-DoF case. The IMU yaw is kept there.
    if beacon is not None and b_w is not None and abs(n_w[2]) > 0.999:
        Xb = _beacon_in_plane(beacon[0], beacon[1], cam, n_c, h)
        dc = (Xb[0] - P[0], Xb[1] - P[1], Xb[2] - P[2])
        Rt = tilt_matrix(Rm)
        vl = _apply(_mat(Rt), dc)  # in the level frame with the same heading
        cr = vl[0] * b_w[1] - vl[1] * b_w[0]
        dt = vl[0] * b_w[0] + vl[1] * b_w[1]
        if math.hypot(cr, dt) > 0.3 * math.sqrt(_dot(b_w, b_w) * _dot(vl, vl)):
            Rm = rot_z(math.atan2(cr, dt)) @ Rt
            R = _mat(Rm)
            used_beacon = True
            diag["beacon_range_residual_m"] = math.sqrt(_dot(dc, dc)) - math.sqrt(_dot(b_w, b_w))
    RP = _apply(R, P)
    C = (L[0] - RP[0], L[1] - RP[1], L[2] - RP[2])
    return C, heading_from_R(Rm), Rm, diag, used_beacon


def _eigvec(q: tuple[float, ...], lam: float) -> Vec | None:
    """Unit eigenvector of the symmetric 3x3 ``q`` for eigenvalue ``lam`` (None if ill-posed)."""
    q00, q01, q02, q11, q12, q22 = q
    r0 = (q00 - lam, q01, q02)
    r1 = (q01, q11 - lam, q12)
    r2 = (q02, q12, q22 - lam)
    best, bn = None, 0.0
    for v in (_cross(r0, r1), _cross(r0, r2), _cross(r1, r2)):
        n2 = _dot(v, v)
        if n2 > bn:
            best, bn = v, n2
    scale = max(_dot(r0, r0), _dot(r1, r1), _dot(r2, r2))
    if best is None or bn <= 1e-20 * scale * scale:
        return None
    k = 1.0 / math.sqrt(bn)
    return (best[0] * k, best[1] * k, best[2] * k)


def _normal_candidates(Q: tuple[float, ...]) -> list[Vec]:
    """The two circle-pose normals of the cone (closed-form 3x3 eigen-decomposition)."""
    q00, q01, q02, q11, q12, q22 = Q
    # eigenvalues of a symmetric 3x3 (Smith 1961): numpy's eigh costs more than the whole solve
    p1 = q01 * q01 + q02 * q02 + q12 * q12
    qm = (q00 + q11 + q22) / 3.0
    p2 = (q00 - qm) ** 2 + (q11 - qm) ** 2 + (q22 - qm) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    if p == 0.0:
        raise SolveError("lamp outline is not the image of a circle")
    b00, b11, b22 = (q00 - qm) / p, (q11 - qm) / p, (q22 - qm) / p
    b01, b02, b12 = q01 / p, q02 / p, q12 / p
    detb = (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    phi = math.acos(max(-1.0, min(1.0, 0.5 * detb))) / 3.0
    hi = qm + 2.0 * p * math.cos(phi)
    lo = qm + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    mid = 3.0 * qm - hi - lo
    sgn = 1.0
    if mid < 0:  # want two positive eigenvalues and one negative
        sgn, hi, mid, lo = -1.0, -lo, -mid, -hi
    l1, l2, l3 = hi, mid, lo
    if not (l1 >= l2 > 0 > l3):
        raise SolveError("lamp outline is not the image of a circle")
    Qs = Q if sgn > 0 else tuple(-x for x in Q)
    e3 = _eigvec(Qs, l3)
    if e3 is None:
        raise SolveError("lamp outline is not the image of a circle")
    if e3[2] < 0:
        e3 = (-e3[0], -e3[1], -e3[2])  # cone axis toward the scene
    e1 = _eigvec(Qs, l1)
    if e1 is None or abs(_dot(e1, e3)) > 1e-6:
        e1 = _basis(e3)[0]  # l1 ~ l2: a circular outline, e1 is arbitrary (and weighs ~0)
    s_ = math.sqrt((l1 - l2) / (l1 - l3))
    t_ = math.sqrt((l2 - l3) / (l1 - l3))
    out: list[Vec] = []
    for sg in (1.0, -1.0):
        n = (
            s_ * e1[0] + sg * t_ * e3[0],
            s_ * e1[1] + sg * t_ * e3[1],
            s_ * e1[2] + sg * t_ * e3[2],
        )
        if _dot(n, e3) > 0:
            n = (-n[0], -n[1], -n[2])  # normal faces the camera
        out.append(n)
    return out


def _solve_6dof(
    Q: tuple[float, ...],
    n_w: Vec,
    rho: float,
    L: Vec,
    beacon: tuple[float, float],
    b_w: Vec,
    cam: tuple[float, ...],
) -> tuple[Vec, float, np.ndarray, dict[str, float], bool]:
    bl = math.sqrt(_dot(b_w, b_w))
    cands = []
    for n_c in _normal_candidates(Q):
        try:
            P, h, _ = _centre_known_normal(Q, n_c, rho)
            Xb = _beacon_in_plane(beacon[0], beacon[1], cam, n_c, h)
        except SolveError:
            continue
        dc = (Xb[0] - P[0], Xb[1] - P[1], Xb[2] - P[2])
        cands.append((abs(math.sqrt(_dot(dc, dc)) - bl), n_c, P, dc))
    if not cands:
        raise SolveError("no consistent lamp pose for this outline and beacon")
    cands.sort(key=lambda c: c[0])
    best = cands[0]
    other = cands[1] if len(cands) > 1 else None
    res, n_c, P, dc = best

    def frame(a: Vec, b: Vec) -> tuple[Vec, Vec, Vec]:
        # TRIAD: a, b orthogonalised against a, and their cross product
        k = _dot(b, a)
        b2 = (b[0] - k * a[0], b[1] - k * a[1], b[2] - k * a[2])
        nb = math.sqrt(_dot(b2, b2))
        if nb < 1e-12:
            raise SolveError("beacon lies on the lamp normal")
        b2 = (b2[0] / nb, b2[1] / nb, b2[2] / nb)
        return a, b2, _cross(a, b2)

    fw, fc = frame(n_w, b_w), frame(n_c, dc)
    # R_wc = [a_w b_w c_w] [a_c b_c c_c]^T, written out
    R = tuple(
        fw[0][i] * fc[0][j] + fw[1][i] * fc[1][j] + fw[2][i] * fc[2][j]
        for i in range(3)
        for j in range(3)
    )
    RP = _apply(R, P)
    C = (L[0] - RP[0], L[1] - RP[1], L[2] - RP[2])
    Rm = np.array(R).reshape(3, 3)
    diag = {"beacon_range_residual_m": res, "range_m": math.sqrt(_dot(P, P))}
    if other is not None:
        diag["other_normal_residual_m"] = other[0]
    return C, heading_from_R(Rm), Rm, diag, True


def conic_pose(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None = None,
    *,
    beacon_yaw: bool = True,
    sigmas: InputSigmas | None = None,
) -> PoseEstimate:
    """Exact camera pose from the lamp ellipse (module docstring).

    Parameters
    ----------
    obs : Observation
        ``ellipse`` required; ``beacon_px`` used for the heading (and required without IMU).
    lamp : Lamp
        ``position``, ``diameter_m``, ``normal``; ``beacon_offset`` to use the beacon.
    camera : CameraIntrinsics
    R_wc : array_like, optional
        IMU orientation. ``None`` selects the 6-DoF beacon solve.
    beacon_yaw : bool
        With ``R_wc`` and a beacon: take the heading from the beacon instead of the IMU.
    sigmas : InputSigmas, optional
        Propagate ellipse (centre, axes, angle), IMU tilt / yaw (yaw only when it is used),
        beacon pixel and lamp survey noise.

    Returns
    -------
    PoseEstimate
        ``mode="best"``; ``R_wc`` is the orientation used (yaw corrected by the beacon, or the
        full 6-DoF estimate).
    """
    try:
        est, fun, x0, sig = _conic_pose(obs, lamp, camera, R_wc, beacon_yaw, sigmas)
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e), "best")
    if fun is None or x0 is None or sig is None:
        return est
    return with_covariance(est, fun, x0, sig)


def _conic_pose(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    beacon_yaw: bool,
    sigmas: InputSigmas | None,
) -> Solved:
    ell: Ellipse | None = obs.ellipse
    if ell is None:
        raise SolveError("missing input: ellipse")
    cu, cv = vec2(ell.center, "ellipse centre")
    major = positive(ell.major_px, "ellipse major axis")
    minor = positive(ell.minor_px, "ellipse minor axis")
    ang = float(ell.angle_rad)
    if not math.isfinite(ang):
        raise SolveError("ellipse angle is not finite")
    rho = 0.5 * positive(lamp.diameter_m, "lamp diameter")
    L = vec3(lamp.position, "lamp position")
    n_w = unit3(lamp.normal, "lamp normal")
    cam = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    beacon = None
    b_w = None
    if obs.beacon_px is not None and lamp.beacon_offset is not None:
        beacon = vec2(obs.beacon_px, "beacon_px")
        b_w = beacon_offset3(lamp)
    Q = _cone(cu, cv, major, minor, ang, cam)
    used = ["ellipse", "diameter", "intrinsics"]
    flags: list[str] = []

    def solve(
        q: tuple[float, ...], r: np.ndarray | None, lp: Vec, bp: tuple[float, float] | None
    ) -> tuple[Vec, float, np.ndarray, dict[str, float], bool]:
        if r is not None:
            return _solve_imu(q, r, n_w, rho, lp, bp, b_w, cam)
        if bp is None or b_w is None:
            raise SolveError(
                "conic-pose without an orientation needs the beacon (pixel and lamp offset)"
            )
        return _solve_6dof(q, n_w, rho, lp, bp, b_w, cam)

    Rm = None if R_wc is None else rotation(R_wc)
    use_b = beacon if (beacon_yaw or Rm is None) else None
    C, heading, Rout, diag, used_beacon = solve(Q, Rm, L, use_b)
    if Rm is not None:
        if use_b is not None and not used_beacon:
            flags.append("beacon-yaw-unavailable")
        used.append("orientation.tilt")
        used.append("beacon_px" if used_beacon else "orientation.yaw")
        if not used_beacon:
            used.append("imu_yaw_as_heading")
    else:
        used.append("beacon_px")
        # tilt from the outline alone: noisy and non-linear, the propagated covariance is
        # optimistic (about 75 % inside the stated 95 % radius on the cheng2024 set-up)
        flags.append("orientation-from-outline")
    if not all(map(math.isfinite, C)):
        raise SolveError("non-finite result")
    est = PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array(C),
        heading_rad=heading,
        R_wc=Rout,
        inputs_used=tuple(used),
        mode="best",
        quality_flags=tuple(flags),
        diagnostics=diag,
    )
    if sigmas is None:
        return est, None, None, None
    bu, bv = beacon if beacon is not None else (0.0, 0.0)
    x_in = np.array([cu, cv, major, minor, ang, 0.0, 0.0, 0.0, bu, bv, *L])
    have_b = used_beacon and beacon is not None
    s_in = np.array(
        [sigmas.pixel_px] * 2
        + [sigmas.axis_px] * 2
        + [sigmas.ellipse_angle_rad]
        + [sigmas.tilt_rad if Rm is not None else 0.0] * 2
        + [sigmas.yaw_rad if (Rm is not None and not have_b) else 0.0]
        + [sigmas.pixel_px if have_b else 0.0] * 2
        + [sigmas.lamp_position_m] * 3
    )

    def fun(p: np.ndarray) -> np.ndarray:
        q = _cone(p[0], p[1], p[2], p[3], p[4], cam)
        r = None if Rm is None else perturb_world(Rm, p[5], p[6], p[7])
        bp = (float(p[8]), float(p[9])) if have_b else None
        return np.array(solve(q, r, (float(p[10]), float(p[11]), float(p[12])), bp)[0])

    return est, fun, x_in, s_in
