"""The multi-lamp measurement model: one problem's arrays, built from the identified lamps.

:class:`Model` holds every measurement of a subset of the input lamps, already whitened by
its sigma (docs/algorithms.md#multi-lamp); :func:`build_model` turns ``(Observation, Lamp)``
pairs into one. The residuals and their Jacobian live in :mod:`.residuals`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._util import SolveError, beacon_offset3, positive, unit3, vec2, vec3
from ..types import CameraIntrinsics, Ellipse, FloatArray, InputSigmas, Lamp, Observation

MIN_SIGMA = 1e-9  # floor of every sigma, so a zero sigma cannot divide by zero

# Unique entries of a symmetric 3x3 as (00, 11, 22, 01, 02, 12).
SYM_I = np.array([0, 1, 2, 0, 0, 1])
SYM_J = np.array([0, 1, 2, 1, 2, 2])


@dataclass(frozen=True)
class Model:
    """The arrays of one multi-lamp problem (a subset of the input lamps).

    ``n`` lamps; ``P`` point features (lamp centres and beacons), ``E`` disc outlines, ``S``
    RSS readings. Lamp indices ``*_lamp`` count within this model (0 .. n-1).

    Attributes
    ----------
    lamp_index : tuple of int
        Input indices (into the caller's pairs) of the model's lamps.
    lamp_xyz, lamp_normal : ndarray, shape (n, 3)
        Surveyed lamp centres (m) and unit facing normals, world frame.
    lamp_sigma_m : ndarray, shape (n,)
        Survey sigma of each lamp's position per axis (the prior on its offset).
    lamp_weight : ndarray, shape (3 n,)
        ``1 / lamp_sigma_m`` repeated per coordinate: the prior rows' whitening.
    point_lamp : ndarray of int, shape (P,)
        Lamp of each point feature.
    point_offset : ndarray, shape (P, 3)
        World offset of the point from its lamp centre (a beacon) or 0 (the centre).
    point_px : ndarray, shape (P, 2)
        Measured pixel of each point feature.
    point_is_beacon : ndarray of bool, shape (P,)
        Whether the point is a beacon (not a lamp centre).
    point_sigma : ndarray, shape (P,)
        Pixel sigma of each point (``pixel_px``, or a centre's own larger one).
    ellipse_lamp : ndarray of int, shape (E,)
        Lamp of each disc outline.
    ellipse_radius_m : ndarray, shape (E,)
        Disc radius (half the surveyed diameter).
    ellipse_meas : ndarray, shape (E, 5)
        Measured outline: centre u, v, mean full axis, shape vector (2)
        (docs/algorithms.md#multi-lamp).
    ellipse_whitening : ndarray, shape (E, 5, 5)
        Whitening of each outline's five numbers.
    rss_lamp : ndarray of int, shape (S,)
        Lamp of each RSS reading.
    rss_log : ndarray, shape (S,)
        ``ln RSS`` measured.
    rss_coef : ndarray, shape (S, 4)
        ``ln K``, the exponents of ``cos phi``, ``cos psi`` and ``d`` of the lamp's RSS model.
    K_inv : ndarray, shape (3, 3)
        Inverse camera matrix.
    conic_map : ndarray, shape (6, 6)
        Linear map of a camera-frame cone to its pixel conic (:func:`conic_map`).
    focal_px, principal_px : ndarray, shape (2,)
        ``(fx, fy)`` and ``(cx, cy)``.
    pd_offset_c, pd_normal_c : ndarray, shape (3,)
        Photodiode offset and unit normal, camera frame.
    rss_sigma : float
        Relative sigma of RSS.
    R_imu : ndarray, shape (3, 3), or None
        IMU orientation prior.
    imu_sigma : ndarray, shape (3,)
        Prior sigmas of its world-frame rotation vector (tilt, tilt, yaw).
    row_lamp : ndarray of int, shape (n_meas,)
        Lamp of each measurement row (for ``d r / d L_i = - d r / d C``).
    flags : tuple of str
        Quality flags raised while building (``ellipse-centre-as-lamp-centre``).
    inputs_used : frozenset of str
        Input kinds that entered the model.
    """

    lamp_index: tuple[int, ...]
    lamp_xyz: FloatArray
    lamp_normal: FloatArray
    lamp_sigma_m: FloatArray
    lamp_weight: FloatArray
    point_lamp: np.ndarray
    point_offset: FloatArray
    point_px: FloatArray
    point_is_beacon: np.ndarray
    point_sigma: FloatArray
    ellipse_lamp: np.ndarray
    ellipse_radius_m: FloatArray
    ellipse_meas: FloatArray
    ellipse_whitening: FloatArray
    rss_lamp: np.ndarray
    rss_log: FloatArray
    rss_coef: FloatArray
    K_inv: FloatArray
    conic_map: FloatArray
    focal_px: FloatArray
    principal_px: FloatArray
    pd_offset_c: FloatArray
    pd_normal_c: FloatArray
    rss_sigma: float
    R_imu: FloatArray | None
    imu_sigma: FloatArray
    row_lamp: np.ndarray
    flags: tuple[str, ...]
    inputs_used: frozenset[str]

    @property
    def n(self) -> int:
        """Number of lamps."""
        return len(self.lamp_index)

    @property
    def n_meas(self) -> int:
        """Number of measurement rows (without the IMU and lamp prior rows)."""
        return 2 * len(self.point_lamp) + 5 * len(self.ellipse_lamp) + len(self.rss_lamp)

    @property
    def n_rows(self) -> int:
        """Number of residual rows: measurements, IMU prior, lamp priors."""
        return self.n_meas + (3 if self.R_imu is not None else 0) + 3 * self.n

    @property
    def dof(self) -> int:
        """Degrees of freedom of the fit (rows minus pose and lamp-offset unknowns)."""
        return self.n_rows - 6 - 3 * self.n


def _outline(
    ell: Ellipse, lamp: Lamp, tag: str, sig: InputSigmas
) -> tuple[float, tuple[float, ...], FloatArray]:
    """Disc radius, the outline's five measured numbers and their whitening.

    Centre (``pixel_px``), mean full axis (``axis_px / sqrt 2``) and the shape vector
    ``(major - minor) / 2 (cos 2 theta, sin 2 theta)``, whitened along it by
    ``axis_px / sqrt 2`` and across by ``(major - minor) ellipse_angle_rad`` floored at
    ``axis_px / sqrt 2`` (docs/algorithms.md#multi-lamp).
    """
    sp = max(float(sig.pixel_px), MIN_SIGMA)
    s_par = max(float(sig.axis_px), MIN_SIGMA) / math.sqrt(2.0)
    cu, cv = vec2(ell.center, f"{tag} ellipse centre")
    major = positive(ell.major_px, f"{tag} ellipse major axis")
    minor = positive(ell.minor_px, f"{tag} ellipse minor axis")
    ang = float(ell.angle_rad)
    if not math.isfinite(ang):
        raise SolveError(f"{tag}: ellipse angle is not finite")
    rho = 0.5 * positive(lamp.diameter_m, f"{tag} diameter")
    dlt = 0.5 * (major - minor)
    c2, s2 = math.cos(2 * ang), math.sin(2 * ang)
    s_perp = max(abs(major - minor) * max(float(sig.ellipse_angle_rad), 0.0), s_par)
    W = np.zeros((5, 5))
    W[0, 0] = W[1, 1] = 1.0 / sp
    W[2, 2] = 1.0 / s_par
    W[3, 3:] = (c2 / s_par, s2 / s_par)
    W[4, 3:] = (-s2 / s_perp, c2 / s_perp)
    return rho, (cu, cv, 0.5 * (major + minor), dlt * c2, dlt * s2), W


def _centre_px(obs: Observation, tag: str) -> tuple[float, float]:
    """The lamp-centre pixel: ``center_px``, else a fitted ellipse's centre."""
    if obs.center_px is not None:
        return vec2(obs.center_px, f"{tag} center_px")
    if obs.ellipse is not None:
        return vec2(obs.ellipse.center, f"{tag} ellipse centre")
    raise SolveError(f"missing input: {tag} center_px")


def _rss_row(obs: Observation, lamp: Lamp, tag: str) -> tuple[float, tuple[float, ...]]:
    """``ln RSS`` and the model's ``(ln K, exponent of cos phi, of cos psi, of d)``."""
    rss = positive(obs.rss, f"{tag} rss")
    mdl = lamp.rss_model
    assert mdl is not None
    m = float(mdl.lambertian_order)
    if mdl.form == "electrical":
        k = positive(mdl.c, f"{tag} rss_model c")
        return math.log(rss), (math.log(k), 2.0 * m, 2.0, 4.0)
    k = positive(mdl.a, f"{tag} rss_model a") * positive(m + 1.0, "m + 1")
    return math.log(rss), (math.log(k), m, float(mdl.receiver_exponent), 2.0)


class _Rows:
    """The lists a model is built from, one measurement appended at a time."""

    def __init__(self) -> None:
        self.lamp: dict[str, list] = {"xyz": [], "normal": [], "sigma": []}
        self.point: dict[str, list] = {
            "lamp": [],
            "offset": [],
            "px": [],
            "beacon": [],
            "sigma": [],
        }
        self.ellipse: dict[str, list] = {"lamp": [], "rho": [], "meas": [], "W": []}
        self.rss: dict[str, list] = {"lamp": [], "log": [], "coef": []}
        self.flags: list[str] = []
        self.used: set[str] = set()

    def add_point(
        self, j: int, offset: Sequence[float], px: Sequence[float], beacon: bool, sigma: float
    ) -> None:
        for key, value in zip(self.point, (j, offset, px, beacon, sigma), strict=True):
            self.point[key].append(value)

    def add_lamp(self, j: int, i: int, obs: Observation, lamp: Lamp, sig: InputSigmas) -> None:
        """Every measurement of input lamp ``i`` (model lamp ``j``)."""
        tag = f"lamp {i}"
        self.lamp["xyz"].append(vec3(lamp.position, f"{tag} position"))
        self.lamp["normal"].append(unit3(lamp.normal, f"{tag} normal"))
        s_l = float(lamp.position_sigma_m or 0.0)
        self.lamp["sigma"].append(max(s_l if s_l > 0 else float(sig.lamp_position_m), MIN_SIGMA))
        if obs.ellipse is not None and lamp.diameter_m is not None:
            for key, value in zip(
                self.ellipse, (j, *_outline(obs.ellipse, lamp, tag, sig)), strict=True
            ):
                self.ellipse[key].append(value)
            self.used.update(("ellipse", "diameter"))
        else:
            own = float(obs.center_sigma_px or 0.0)
            sigma = max(float(sig.pixel_px), own, MIN_SIGMA)
            self.add_point(j, (0.0, 0.0, 0.0), _centre_px(obs, tag), False, sigma)
            if obs.ellipse is not None and "ellipse-centre-as-lamp-centre" not in self.flags:
                self.flags.append("ellipse-centre-as-lamp-centre")
            self.used.add("center_px")
        if obs.beacon_px is not None and lamp.beacon_offset is not None:
            beacon_px = vec2(obs.beacon_px, f"{tag} beacon_px")
            self.add_point(
                j, beacon_offset3(lamp), beacon_px, True, max(float(sig.pixel_px), MIN_SIGMA)
            )
            self.used.add("beacon_px")

    def add_rss(self, j: int, i: int, obs: Observation, lamp: Lamp) -> None:
        log_rss, coef = _rss_row(obs, lamp, f"lamp {i}")
        for key, value in zip(self.rss, (j, log_rss, coef), strict=True):
            self.rss[key].append(value)
        self.used.add("rss")


def _array(values: list, width: int = 0, dtype: type = float) -> np.ndarray:
    a: np.ndarray = np.array(values, dtype=dtype)
    return a.reshape(-1, width) if width else a


def _imu_sigma(sig: InputSigmas) -> FloatArray:
    tilt = max(float(sig.tilt_rad), MIN_SIGMA)
    return np.array([tilt, tilt, max(float(sig.yaw_rad), MIN_SIGMA)])


def build_model(
    pairs: Sequence[tuple[Observation, Lamp]],
    idx: Sequence[int],
    camera: CameraIntrinsics,
    R_imu: FloatArray | None,
    sig: InputSigmas,
    use_rss: bool,
) -> Model:
    """The model of input lamps ``idx`` of ``pairs``; :class:`SolveError` on invalid input."""
    fx, fy = positive(camera.fx, "fx"), positive(camera.fy, "fy")
    cx, cy = float(camera.cx), float(camera.cy)
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise SolveError("principal point is not finite")
    rows = _Rows()
    for j, i in enumerate(idx):
        obs, lamp = pairs[i]
        rows.add_lamp(j, i, obs, lamp, sig)
        if use_rss and obs.rss is not None and lamp.rss_model is not None:
            rows.add_rss(j, i, obs, lamp)
    pd_n = (0.0, 0.0, 1.0) if camera.pd_normal_c is None else unit3(camera.pd_normal_c, "pd normal")
    sL = _array(rows.lamp["sigma"])
    pt, el, rs = rows.point, rows.ellipse, rows.rss
    point_lamp, ellipse_lamp = _array(pt["lamp"], dtype=int), _array(el["lamp"], dtype=int)
    rss_lamp = _array(rs["lamp"], dtype=int)
    return Model(
        lamp_index=tuple(idx),
        lamp_xyz=_array(rows.lamp["xyz"], 3),
        lamp_normal=_array(rows.lamp["normal"], 3),
        lamp_sigma_m=sL,
        lamp_weight=1.0 / np.repeat(sL, 3),
        point_lamp=point_lamp,
        point_offset=_array(pt["offset"], 3),
        point_px=_array(pt["px"], 2),
        point_is_beacon=_array(pt["beacon"], dtype=bool),
        point_sigma=_array(pt["sigma"]),
        ellipse_lamp=ellipse_lamp,
        ellipse_radius_m=_array(el["rho"]),
        ellipse_meas=_array(el["meas"], 5),
        ellipse_whitening=_array(el["W"]).reshape(-1, 5, 5),
        rss_lamp=rss_lamp,
        rss_log=_array(rs["log"]),
        rss_coef=_array(rs["coef"], 4),
        K_inv=_k_inv(fx, fy, cx, cy),
        conic_map=conic_map(fx, fy, cx, cy),
        focal_px=np.array([fx, fy]),
        principal_px=np.array([cx, cy]),
        pd_offset_c=np.array(vec3(camera.pd_offset_c, "pd_offset_c")),
        pd_normal_c=np.array(pd_n),
        rss_sigma=max(float(sig.rss_rel), MIN_SIGMA),
        R_imu=R_imu,
        imu_sigma=_imu_sigma(sig),
        row_lamp=np.concatenate(
            [np.repeat(point_lamp, 2), np.repeat(ellipse_lamp, 5), rss_lamp]
        ).astype(int),
        flags=tuple(rows.flags),
        inputs_used=frozenset(rows.used),
    )


def _k_inv(fx: float, fy: float, cx: float, cy: float) -> FloatArray:
    return np.array([[1.0 / fx, 0.0, -cx / fx], [0.0, 1.0 / fy, -cy / fy], [0.0, 0.0, 1.0]])


@functools.lru_cache(maxsize=64)
def conic_map(fx: float, fy: float, cx: float, cy: float) -> FloatArray:
    """6x6 ``G`` with ``sym(T^T Q T) = G sym(Q)``, ``T = K^-1`` (linear in ``Q``; read-only)."""
    T = _k_inv(fx, fy, cx, cy)
    G = np.zeros((6, 6))
    for c in range(6):
        Q = np.zeros((3, 3))
        Q[SYM_I[c], SYM_J[c]] = Q[SYM_J[c], SYM_I[c]] = 1.0
        G[:, c] = (T.T @ Q @ T)[SYM_I, SYM_J]
    G.setflags(write=False)
    return G
