"""The paper scenarios (``chen2024``, ``cheng2024``, ``hou2016``) and a ``building`` scenario.

Each scenario fixes the lamps at their TRUE positions, the NOMINAL camera profile the phone
reports, the receiver poses (true), Chen-style calibration poses where the method needs them,
the rooms whose walls reflect light onto a photodiode, and the paper's reported figures.
Nuisance (true camera vs. nominal, survey error, IMU noise, pixel noise) is applied later by
:mod:`client.sim.dataset` from :class:`client.sim.nuisance.Nuisance`.

Parameters come from the papers and docs/simulator.md#scenarios. Where both are silent, the
choice is written next to the code and in :data:`Scenario.notes` (copied into ``scenario.json``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from client.sim.geometry import (
    Pose,
    disc_boundary,
    disc_visibility,
    euler_to_matrix,
    rot_y,
    rot_z,
)
from client.sim.models import (
    Beacon,
    Camera,
    ItfModulation,
    Lamp,
    Photodiode,
    PwmModulation,
    RssModel,
)
from client.sim.nuisance import Nuisance
from client.sim.render import RenderSettings
from client.sim.rss import Room

__all__ = [
    "SCENARIOS",
    "CalibrationSpec",
    "PoseSpec",
    "Scenario",
    "build_scenario",
    "scenario_names",
]


@dataclass(frozen=True)
class PoseSpec:
    """One receiver pose to simulate.

    Parameters
    ----------
    pose : Pose
        True camera pose (optical centre, ``R_wc``).
    condition : mapping
        Keys the report groups by (``height_m``, ``tilt_deg``, ``variant``, ...).
    level : int
        Level ordinal the receiver is on; only that level's lamps are seen (floors are opaque).
    receiver_height_m : float or None
        Sent as the request's ``receiver_height_m`` (null unless the set-up gives it).
    extra : mapping
        More truth to record (grid point, repeat index, receiver centre, ...).
    """

    pose: Pose
    condition: Mapping[str, Any]
    level: int = 0
    receiver_height_m: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class CalibrationSpec:
    """Chen et al.'s three reference observations for one vertical distance.

    ``poses[0]`` and ``poses[1]`` are at known receiver positions, ``poses[2]`` is ``poses[1]``
    turned by 90° about the optical axis.
    """

    lamp_id: str
    vertical_distance_m: float
    condition: Mapping[str, Any]
    poses: tuple[Pose, Pose, Pose]
    level: int = 0


@dataclass(frozen=True)
class Scenario:
    """Everything needed to simulate a data set (before nuisance)."""

    name: str
    title: str
    building: Mapping[str, Any]
    levels: tuple[Mapping[str, Any], ...]
    lamps: tuple[Lamp, ...]
    camera: Camera
    poses: tuple[PoseSpec, ...]
    nuisance: Nuisance = field(default_factory=Nuisance)
    render: RenderSettings = field(default_factory=RenderSettings)
    rooms: Mapping[int, Room] = field(default_factory=dict)
    calibrations: tuple[CalibrationSpec, ...] = ()
    paper: Mapping[str, Any] | None = None
    algorithms: tuple[str, ...] = ("auto",)
    identify_by: Literal["lamp_id", "signal"] = "lamp_id"
    notes: tuple[str, ...] = ()
    #: Per lamp id, where an installer surveys its RSS before deployment (photodiode world
    #: positions, facing up): ``onelamp eval --setup`` fits best mode's RSS model to them.
    rss_survey: Mapping[str, tuple[tuple[float, float, float], ...]] = field(default_factory=dict)

    def lamps_on_level(self, level: int) -> tuple[Lamp, ...]:
        """Lamps of one level."""
        return tuple(lamp for lamp in self.lamps if lamp.level == level)


def _level_pose(
    position: tuple[float, float, float], yaw: float, pitch: float = 0.0, roll: float = 0.0
) -> Pose:
    return Pose.from_euler(position, yaw, pitch, roll)


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


# --------------------------------------------------------------------------- chen2024


def chen2024(rng: np.random.Generator) -> Scenario:
    """Chen et al., IEEE Access 2024: single LED with a beacon, ITF at 20 kHz.

    Lamp Ø 14 cm at (0.5, 0.5, 2.0) m, Vivo Y3 rear camera 4160 × 3120 (f 4 mm → fx ≈ 3571 px),
    exposure 80 µs (1/12 000 s), row time 10 µs. Test planes 2.0 m and 1.5 m below the lamp,
    7 × 7 points, 5 azimuths each, level (tilt σ 0.2°); three reference poses per plane.
    """
    lamp = Lamp(
        lamp_id="L-017",
        position=(0.5, 0.5, 2.0),
        diameter_m=0.14,
        lambertian_order=1.0,
        optical_power_w=20.0,
        modulation=ItfModulation("47", unit_hz=20_000.0, wide_ratio=3, quiet_units=10),
        beacon=Beacon((0.085, 0.0), 0.012),
    )
    cam = Camera(
        camera_id="vivo-y3",
        width=4160,
        height=3120,
        fx=3571.0,
        fy=3571.0,
        cx=2080.0,
        cy=1560.0,
        row_time_s=10e-6,
        exposure_s=80e-6,
    )
    tilt_sigma = 0.2
    # 7 x 7 points: the interior nodes of an 8 x 8 division of the 1 m square (12.5 cm apart).
    grid = [(i + 1) / 8.0 for i in range(7)]
    poses: list[PoseSpec] = []
    cals: list[CalibrationSpec] = []
    for h in (2.0, 1.5):
        z = lamp.position[2] - h
        for iy, y in enumerate(grid):
            for ix, x in enumerate(grid):
                phase = float(rng.uniform(0.0, 72.0))
                for k in range(5):
                    pitch, roll = rng.normal(0.0, tilt_sigma, size=2)
                    yaw = _wrap(phase + 72.0 * k)
                    poses.append(
                        PoseSpec(
                            _level_pose((x, y, z), yaw, float(pitch), float(roll)),
                            {"height_m": h},
                            receiver_height_m=z,
                            extra={"grid_point": [x, y], "grid_index": [ix, iy], "azimuth": k},
                        )
                    )
        refs = []
        for pos, yaw in (((0.2, 0.3, z), 0.0), ((0.8, 0.7, z), 0.0), ((0.8, 0.7, z), 90.0)):
            pitch, roll = rng.normal(0.0, tilt_sigma, size=2)
            refs.append(_level_pose(pos, yaw, float(pitch), float(roll)))
        cals.append(CalibrationSpec(lamp.lamp_id, h, {"height_m": h}, (refs[0], refs[1], refs[2])))
    paper = {
        "reference": "Chen et al., IEEE Access 2024",
        "algorithm": "beacon-linear",
        "group_by": ["height_m"],
        "conditions": {
            "height_m=2.0": {"mean_cm": 1.17, "max_cm": 2.95, "min_cm": 0.05, "p90_cm": 2.21},
            "height_m=1.5": {"mean_cm": 1.00, "max_cm": 1.91, "min_cm": 0.02, "p90_cm": 1.51},
        },
        "timing_ms": {"mean": 16.38, "max": 35.19},
        "note": "the paper's mean is over per-point averages of the 5 azimuth fixes; "
        "max/min are single measurements",
    }
    return Scenario(
        name="chen2024",
        title="Chen et al. 2024: single LED with a beacon (ITF 20 kHz)",
        building={"building_id": "chen2024", "name": "Chen et al. 2024 test rig (1 x 1 x 2 m)"},
        levels=({"ordinal": 0, "short_name": "G", "elevation_m": 0.0},),
        lamps=(lamp,),
        camera=cam,
        poses=tuple(poses),
        calibrations=tuple(cals),
        paper=paper,
        algorithms=("beacon-linear", "ellipse-pinhole", "auto"),
        notes=(
            "7x7 grid = interior nodes of an 8x8 division of the 1 m square (0.125..0.875 m): a "
            "grid reaching the square's corners would put the lamp outside the 4160x3120 frame "
            "at 1.5 m for some azimuths",
            "5 azimuths per point: a random phase in [0, 72) deg plus k * 72 deg",
            "references: 1 at (0.2, 0.3), 2 at (0.8, 0.7), 3 = 2 turned by yaw +90 deg, on each "
            "test plane, with the same tilt sigma 0.2 deg",
            "receiver_height_m is given (the test plane is known in Chen's set-up)",
        ),
    )


# --------------------------------------------------------------------------- cheng2024


def _cheng_pose(
    lamp: Lamp, cam: Camera, position: tuple[float, float, float], tilt_deg: float
) -> Pose:
    """Camera at ``position`` tilted by ``tilt_deg`` toward the lamp, turned about its optical
    axis (0 to 90° in 2.5° steps) so that the lamp's imaged rim stays farthest inside the frame.

    A turn ``δ`` about the optical axis (``R_wc = base · Rz(δ)``) rotates the normalised image
    coordinates by ``-δ``, so all candidates are scored from one projection.
    """
    x, y, _ = position
    radial = math.atan2(lamp.position[1] - y, lamp.position[0] - x)
    base = rot_z(radial) @ rot_y(math.radians(tilt_deg))
    rim = disc_boundary(lamp.position, lamp.normal, lamp.diameter_m, 64)
    Pc = (rim - np.asarray(position)) @ base  # base camera frame
    xn, yn = Pc[:, 0] / Pc[:, 2], Pc[:, 1] / Pc[:, 2]
    turns = np.radians(np.arange(0.0, -90.01, -2.5))[:, None]
    c, s = np.cos(turns), np.sin(turns)
    u = cam.fx * (c * xn + s * yn) + cam.cx
    v = cam.fy * (-s * xn + c * yn) + cam.cy
    margin = np.minimum.reduce([u, cam.width - 1 - u, v, cam.height - 1 - v]).min(axis=1)
    if np.any(Pc[:, 2] <= 0):
        margin[:] = 0.0
    best = float(turns[int(np.argmax(margin)), 0])
    return Pose.from_matrix(position, base @ rot_z(best))


def cheng2024(rng: np.random.Generator) -> Scenario:
    """Cheng et al., Photonics 2024: ellipse fitting with IMU tilt, PWM 2 kHz 50 %.

    Lamp Ø 17.4 cm at (0, 0, 1.8) m, camera 2046 × 1080 with f 3.6 mm (fx ≈ 1194 px), exposure
    125 µs, row time 30 µs. 16 points (4 × 4 over 0.8 × 0.8 m), camera-lamp vertical distances
    0.6/0.8/1.4/1.6/1.8 m, tilts 0/15/30/45° toward the lamp, 5 repeats.
    """
    del rng  # the layout is fully specified
    lamp = Lamp(
        lamp_id="L-1",
        position=(0.0, 0.0, 1.8),
        diameter_m=0.174,
        lambertian_order=1.0,
        optical_power_w=3.0,
        modulation=PwmModulation(2000.0, 0.5),
    )
    cam = Camera(
        camera_id="cheng-phone",
        width=2046,
        height=1080,
        fx=1194.0,
        fy=1194.0,
        cx=1023.0,
        cy=540.0,
        row_time_s=30e-6,
        exposure_s=125e-6,
    )
    grid = [-0.3, -0.1, 0.1, 0.3]  # cell centres of a 4 x 4 division of the 0.8 m square
    poses: list[PoseSpec] = []
    for h in (0.6, 0.8, 1.4, 1.6, 1.8):
        z = lamp.position[2] - h
        for tilt in (0.0, 15.0, 30.0, 45.0):
            for iy, y in enumerate(grid):
                for ix, x in enumerate(grid):
                    pose = _cheng_pose(lamp, cam, (x, y, z), tilt)
                    for rep in range(5):
                        poses.append(
                            PoseSpec(
                                pose,
                                {"height_m": h, "tilt_deg": tilt},
                                extra={"grid_point": [x, y], "grid_index": [ix, iy], "repeat": rep},
                            )
                        )
    paper = {
        "reference": "Cheng et al., Photonics 2024",
        "algorithm": "ellipse-pinhole",
        "group_by": [],
        "conditions": {
            "all": {"mean_cm": 4.74, "max_cm": 10.62, "min_cm": 1.41, "p90_cm": 8.13},
        },
        "timing_ms": {"mean": 53.54},
        "note": "the paper averages the 5 repeats of each point into one result",
    }
    return Scenario(
        name="cheng2024",
        title="Cheng et al. 2024: ellipse + IMU tilt (PWM 2 kHz 50 %)",
        building={
            "building_id": "cheng2024",
            "name": "Cheng et al. 2024 test space (80 x 80 x 180 cm)",
        },
        levels=({"ordinal": 0, "short_name": "G", "elevation_m": 0.0},),
        lamps=(lamp,),
        camera=cam,
        poses=tuple(poses),
        paper=paper,
        algorithms=("ellipse-pinhole", "auto"),
        notes=(
            "4x4 points = cell centres of a 4x4 division of the 0.8 m square (+-0.1, +-0.3 m)",
            "height_m is the camera-lamp vertical distance; the camera is at z = 1.8 - height_m",
            "tilt is toward the lamp (the paper tilts both half axes toward the centre); the "
            "phone is also turned about its optical axis (0..90 deg, the turn that keeps the "
            "lamp's rim farthest inside the nominal 2046x1080 frame), since the lamp can lie "
            "40 deg off-axis (inner points at 45 deg tilt) or 35 deg (corners at 0.6 m, level)",
            "at 45 deg tilt and 1.4-1.8 m the inner points' lamp sits a few pixels inside the "
            "frame edge at best: with the principal-point error some of those frames show it "
            "cut by the edge (no observation), as the paper's camera geometry implies",
            "the 5 repeats share the true pose and differ in IMU and pixel noise",
        ),
    )


# --------------------------------------------------------------------------- hou2016

_HOU_VARIANTS: dict[str, dict[str, Any]] = {
    # level-local coordinates in a 4 x 6 x 3 m room; "wall" LED faces +y from the y = 0 wall
    "centre": {
        "position": (2.0, 3.0, 3.0),
        "normal": (0.0, 0.0, -1.0),
        "ys": (0, 0.2, 0.4, 0.6, 0.8),
    },
    "edge": {
        "position": (3.0, 3.0, 3.0),
        "normal": (0.0, 0.0, -1.0),
        "ys": (0, 0.2, 0.4, 0.6, 0.8),
    },
    "wall": {
        "position": (2.0, 0.0, 2.5),
        "normal": (0.0, 1.0, 0.0),
        "ys": (0.1, 0.3, 0.5, 0.7, 0.9),
    },
}


# Survey grid offsets from the test grid's first point: midway between the 0.2 m test steps,
# so every survey point is at least 0.14 m from every test point.
_HOU_SURVEY_OFFSETS = (-0.5, -0.1, 0.3, 0.7, 1.1)


def hou2016(rng: np.random.Generator) -> Scenario:
    """Hou et al., IEEE Photonics J. 2016: RSS/AoA hybrid with a photodiode and a gyroscope.

    Cree XM-L LED (semi-angle 62.5°, m = 0.897, c = 0.76e-4), point-like; three variants (ceiling
    centre of a 4 × 6 × 3 m room, ceiling edge 1 m from a wall, wall-mounted facing +y), each on its
    own level so they never see each other. 5 × 5 receiver points 0-0.8 m in steps of 0.2 m from
    the LED's foot point, 2 m below the LED. iPhone-6-front-like camera (z1 = fx = 1230 px) with a
    PD; camera and PD 5 cm either side of the receiver centre. NLoS from walls and ceiling on.
    """
    del rng
    cam = Camera(
        camera_id="iphone6-front",
        width=1280,
        height=960,
        fx=1230.0,
        fy=1230.0,
        cx=640.0,
        cy=480.0,
        row_time_s=30e-6,
        exposure_s=125e-6,
        # PD 10 cm from the lens along the phone's long axis (image +v), facing like the camera
        photodiode=Photodiode((0.0, 0.10, 0.0), (0.0, 0.0, 1.0)),
    )
    m = 0.897
    lamps: list[Lamp] = []
    levels: list[dict[str, Any]] = []
    rooms: dict[int, Room] = {}
    poses: list[PoseSpec] = []
    survey: dict[str, tuple[tuple[float, float, float], ...]] = {}
    yaw = -90.0  # phone top (-v) toward -x: camera x_c = world -y, y_c = world +x
    R = euler_to_matrix(yaw, 0.0, 0.0)
    for ordinal, (variant, spec) in enumerate(_HOU_VARIANTS.items()):
        elev = 10.0 * ordinal
        lx, ly, lz = spec["position"]
        levels.append({"ordinal": ordinal, "short_name": variant, "elevation_m": elev})
        rooms[ordinal] = Room(0.0, 4.0, 0.0, 6.0, elev, elev + 3.0, reflectivity=0.8, patch_m=0.1)
        lamp = Lamp(
            lamp_id=f"XML-{variant}",
            position=(lx, ly, elev + lz),
            diameter_m=0.005,
            level=ordinal,
            normal=spec["normal"],
            lambertian_order=m,
            optical_power_w=1.0,
            modulation=PwmModulation(200_000.0, 0.5),
            rss_model=RssModel("electrical", m, c=0.76e-4),
        )
        lamps.append(lamp)
        zr = elev + lz - 2.0
        room = rooms[ordinal]
        survey[lamp.lamp_id] = tuple(
            (lx + dx, ly + spec["ys"][0] + dy, zr)
            for dy in _HOU_SURVEY_OFFSETS
            for dx in _HOU_SURVEY_OFFSETS
            if room.x_min + 0.1 <= lx + dx <= room.x_max - 0.1
            and room.y_min + 0.1 <= ly + spec["ys"][0] + dy <= room.y_max - 0.1
        )
        for iy, dy in enumerate(spec["ys"]):
            for ix, dx in enumerate((0.0, 0.2, 0.4, 0.6, 0.8)):
                centre = np.array([lx + dx, ly + dy, zr])
                cam_pos = centre + R @ np.array([0.0, -0.05, 0.0])  # 5 cm toward the phone top
                poses.append(
                    PoseSpec(
                        Pose.from_matrix(tuple(cam_pos), R),
                        {"variant": variant},
                        level=ordinal,
                        extra={
                            "grid_point": [dx, dy],
                            "grid_index": [ix, iy],
                            "receiver_center": {
                                "x": float(centre[0]),
                                "y": float(centre[1]),
                                "z": float(centre[2]),
                            },
                        },
                    )
                )
    paper = {
        "reference": "Hou et al., IEEE Photonics J. 2016",
        "algorithm": "rss-aoa",
        "group_by": ["variant"],
        "conditions": {
            "variant=centre": {"mean_cm": 7.3, "max_cm": 16.2, "min_cm": 2.1},
            "variant=edge": {"mean_cm": 19.1, "max_cm": 33.4, "min_cm": 8.5},
            "variant=wall": {"mean_cm": 67.2},
        },
        "components": {
            "aoa_only": {"variant=centre": {"mean_cm": 5.8}, "variant=wall": {"mean_cm": 57.6}},
            "rss_only": {"variant=centre": {"mean_cm": 6.8}, "variant=edge": {"mean_cm": 19.5}},
        },
        "note": "errors are measured at the receiver; here truth is the camera's optical centre",
    }
    return Scenario(
        name="hou2016",
        title="Hou et al. 2016: RSS/AoA hybrid with a photodiode (NLoS on)",
        building={"building_id": "hou2016", "name": "Hou et al. 2016 rooms (4 x 6 x 3 m)"},
        levels=tuple(levels),
        lamps=tuple(lamps),
        camera=cam,
        poses=tuple(poses),
        rooms=rooms,
        # a bare LED die is far brighter than a lamp's diffuser: its blob saturates
        render=RenderSettings(lamp_level_dn=1500.0),
        paper=paper,
        algorithms=("rss-aoa", "auto"),
        rss_survey=survey,
        notes=(
            "each variant is its own level, 10 m apart, so that its room, lamp and reflections "
            "are separate; room 4 x 6 x 3 m, walls and ceiling reflectivity 0.8 (Komine & "
            "Nakagawa), patches of 10 cm",
            "LED diameter 5 mm (point-like), rendered at 1500 DN radiance so that its few-pixel "
            "blob saturates like a bare LED die; 200 kHz OOK as a PWM 200 kHz 50 % signal (no "
            "visible stripes: the camera only measures the AoA, as in the paper)",
            "wall LED at 2.5 m on the y = 0 wall facing +y; points x 0..0.8, y 0.1..0.9 m "
            "(the paper's Table 2)",
            "phone level, yaw -90 deg (its top toward -x), camera 5 cm toward the top from the "
            "receiver centre, PD 5 cm the other way, both facing up; so the whole 0.8 m grid "
            "stays in the 1280x960 frame",
            "RSS survey (scenario.json rss_survey, what an installer would measure): per LED a "
            "0.4 m grid on the receivers' plane, -0.5..1.1 m from the test grid's corner, "
            "clipped 0.1 m inside the room, midway between test points (>= 0.14 m from each); "
            "the PD level, same noise, NLoS on; best mode fits the RSS model to it, paper mode "
            "keeps the paper's c and m",
        ),
    )


# --------------------------------------------------------------------------- building

_OFFICE_FREQS = (1000.0, 1250.0, 1500.0, 1750.0, 2000.0, 2250.0, 2500.0, 2750.0)
_OFFICE_DUTIES = (0.3, 0.5, 0.7)
_CORRIDOR_CODES = ("10", "12", "23", "34", "47", "56", "61", "78", "85", "90")


def building(rng: np.random.Generator, n_poses: int = 200) -> Scenario:
    """A corridor (level 0, ITF lamps with beacons) and an office floor (level 1, PWM lamps).

    Corridor 30 × 2.4 m, ceiling 2.6 m, 10 lamps Ø 15 cm every 3 m with distinct 2-digit ITF
    codes. Office 12 × 9 m on level 1 (elevation 3.5 m), ceiling 2.8 m, 6 × 4 lamps Ø 20 cm with
    distinct (frequency, duty) pairs, 1000-2750 Hz × {0.3, 0.5, 0.7}. Phones 1.2-1.6 m above the
    floor, yaw uniform, roll and pitch N(0, 10°) clipped at ±35°; a pose is kept when at least one
    lamp of its level is at least partly in view, so some frames have lamps cut by the edge.
    """
    corridor_h, office_h, office_elev = 2.6, 2.8, 3.5
    lamps: list[Lamp] = []
    for i, code in enumerate(_CORRIDOR_CODES):
        lamps.append(
            Lamp(
                lamp_id=f"C-{i + 1:02d}",
                position=(1.5 + 3.0 * i, 1.2, corridor_h),
                diameter_m=0.15,
                level=0,
                modulation=ItfModulation(code),
                beacon=Beacon((0.09, 0.0), 0.012),
                optical_power_w=12.0,
            )
        )
    k = 0
    for iy, y in enumerate((1.5, 3.5, 5.5, 7.5)):
        for ix, x in enumerate((1.0, 3.0, 5.0, 7.0, 9.0, 11.0)):
            f = _OFFICE_FREQS[k % len(_OFFICE_FREQS)]
            duty = _OFFICE_DUTIES[k // len(_OFFICE_FREQS)]
            lamps.append(
                Lamp(
                    lamp_id=f"O-{iy + 1}{ix + 1}",
                    position=(x, y, office_elev + office_h),
                    diameter_m=0.20,
                    level=1,
                    modulation=PwmModulation(f, duty),
                    optical_power_w=18.0,
                )
            )
            k += 1
    cam = Camera(
        camera_id="phone-12mp",
        width=4000,
        height=3000,
        fx=3100.0,
        fy=3100.0,
        cx=2000.0,
        cy=1500.0,
        row_time_s=8e-6,
        exposure_s=60e-6,
    )
    scen = Scenario(
        name="building",
        title="Building: corridor (ITF + beacons) and office floor (PWM)",
        building={"building_id": "hq", "name": "OneLamp HQ (simulated)"},
        levels=(
            {"ordinal": 0, "short_name": "G", "elevation_m": 0.0},
            {"ordinal": 1, "short_name": "1", "elevation_m": office_elev},
        ),
        lamps=tuple(lamps),
        camera=cam,
        poses=(),
        identify_by="signal",
        algorithms=("auto",),
        notes=(
            "observations name their lamp by the decoded signal, not by lamp_id",
            "poses are rejection-sampled until a lamp of the level is at least partly in view",
        ),
    )

    def in_view(pose: Pose, level: int) -> bool:
        return any(
            disc_visibility(
                lamp.position, lamp.normal, lamp.diameter_m, pose, cam, cam.width, cam.height
            )
            != "none"
            for lamp in scen.lamps_on_level(level)
        )

    poses: list[PoseSpec] = []
    while len(poses) < n_poses:
        office = bool(rng.uniform() < 0.6)
        if office:
            level, elev = 1, office_elev
            x, y = rng.uniform(0.3, 11.7), rng.uniform(0.3, 8.7)
        else:
            level, elev = 0, 0.0
            x, y = rng.uniform(0.3, 29.7), rng.uniform(0.3, 2.1)
        z = elev + rng.uniform(1.2, 1.6)
        yaw = rng.uniform(-180.0, 180.0)
        pitch, roll = np.clip(rng.normal(0.0, 10.0, size=2), -35.0, 35.0)
        pose = Pose.from_euler(
            (float(x), float(y), float(z)), float(yaw), float(pitch), float(roll)
        )
        if not in_view(pose, level):
            continue
        poses.append(
            PoseSpec(
                pose,
                {"area": "office" if office else "corridor"},
                level=level,
            )
        )
    return replace(scen, poses=tuple(poses))


SCENARIOS: dict[str, Callable[[np.random.Generator], Scenario]] = {
    "chen2024": chen2024,
    "cheng2024": cheng2024,
    "hou2016": hou2016,
    "building": building,
}


def scenario_names() -> list[str]:
    """Names accepted by :func:`build_scenario`."""
    return list(SCENARIOS)


def build_scenario(name: str, rng: np.random.Generator) -> Scenario:
    """Build a scenario by name; ``rng`` draws its random layout (azimuths, building poses).

    Raises
    ------
    KeyError
        For an unknown name.
    """
    try:
        factory = SCENARIOS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}") from None
    return factory(rng)
