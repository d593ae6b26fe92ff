"""Write simulated data sets and read data sets (simulated or captured) in one layout.

Layout::

    DATASET/
      scenario.json   building, levels, lamps (surveyed), camera (nominal), true_camera,
                      true_lamps, calibration, nuisance, paper, algorithms, rss_survey
                      (photodiode survey rows per lamp, or null), ...
      frames/         JPEG/PNG images (empty with --no-frames)
      truth.jsonl     one JSON object per frame

Each ``truth.jsonl`` line holds the true pose, the ready ``POST /v1/locate`` body the phone
would send (ideal features: the truth projected through the TRUE camera plus pixel noise; the
orientation from the noisy IMU; the nominal camera's id), and the ``POST /v1/locate/frame``
``meta``. Randomness: one ``numpy.random.Generator`` is split into independent streams (layout,
true camera, survey, per-frame), and the per-frame streams are spawned for every pose before any
is used, so ``limit=N`` writes exactly the first N frames of the full data set and turning
frames on or off does not change a single number.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from client.sim.geometry import (
    Ellipse,
    Pose,
    beacon_center,
    disc_visibility,
    image_ellipse,
    project_points,
)
from client.sim.models import Camera, Lamp
from client.sim.render import encode_image, render_frame, waveform_for
from client.sim.rss import RssReading, rss
from client.sim.scenarios import CalibrationSpec, PoseSpec, Scenario, build_scenario

__all__ = [
    "FORMAT",
    "Dataset",
    "DatasetSummary",
    "FrameRecord",
    "LampTruth",
    "condition_key",
    "generate_dataset",
    "iter_frames",
    "lamp_truth",
    "load_dataset",
    "simulate",
]

FORMAT = "onelamp-dataset/1"
# An ellipse is reported only when its minor axis is at least this long (a point-like LED's
# blob has no meaningful outline).
MIN_ELLIPSE_MINOR_PX = 8.0


# --------------------------------------------------------------------------- true features


@dataclass(frozen=True)
class LampTruth:
    """What an ideal camera (the TRUE one) sees of one lamp, before measurement noise.

    Attributes
    ----------
    lamp_id : str
    visibility : {"full", "partial", "none"}
    projected_center_px : tuple of float
        Projection of the lamp centre (not the ellipse centre: they differ off-axis).
    ellipse : Ellipse or None
        Image ellipse of the rim (its centre is what a blob/ellipse fit measures).
    beacon_px : tuple of float or None
        Centre of the beacon's image (its ellipse centre), when the beacon is fully in view.
    rss : RssReading or None
        Photodiode reading (LoS, LoS + NLoS) when the camera has a PD and the lamp a model.
    """

    lamp_id: str
    visibility: str
    projected_center_px: tuple[float, float] | None = None
    ellipse: Ellipse | None = None
    beacon_px: tuple[float, float] | None = None
    rss: RssReading | None = None

    def to_body(self) -> dict[str, Any]:
        """JSON record (``truth.features[]``)."""
        d: dict[str, Any] = {"lamp_id": self.lamp_id, "visibility": self.visibility}
        if self.projected_center_px is not None:
            d["projected_center_px"] = list(self.projected_center_px)
        if self.ellipse is not None:
            d["ellipse"] = self.ellipse.to_body()
        if self.beacon_px is not None:
            d["beacon_px"] = list(self.beacon_px)
        if self.rss is not None:
            d["rss"] = {"los": self.rss.los, "total": self.rss.total}
        return d


def _pd_pose(pose: Pose, cam: Camera) -> tuple[np.ndarray, np.ndarray] | None:
    if cam.photodiode is None:
        return None
    R = pose.R_wc
    pos = pose.C + R @ np.asarray(cam.photodiode.offset_m, dtype=float)
    nrm = R @ np.asarray(cam.photodiode.normal, dtype=float)
    return pos, nrm / np.linalg.norm(nrm)


def lamp_truth(
    lamp: Lamp,
    pose: Pose,
    cam: Camera,
    room: Any = None,
    margin_px: float = 1.0,
) -> LampTruth:
    """True, noise-free features of ``lamp`` seen by camera ``cam`` at ``pose``.

    Parameters
    ----------
    lamp : Lamp
        The lamp at its TRUE position.
    pose : Pose
        True camera pose.
    cam : Camera
        The TRUE camera.
    room : Room, optional
        For first-order reflections in the RSS.
    margin_px : float
        A lamp is ``"full"`` when its whole rim is this far inside the frame.
    """
    vis = disc_visibility(
        lamp.position, lamp.normal, lamp.diameter_m, pose, cam, cam.width, cam.height, margin_px
    )
    if vis != "full":
        return LampTruth(lamp.lamp_id, vis)
    uv, _ = project_points(np.asarray([lamp.position]), pose, cam)
    ell = image_ellipse(lamp.position, lamp.normal, lamp.diameter_m, pose, cam)
    beacon_px = None
    if lamp.beacon is not None:
        bc = beacon_center(lamp.position, lamp.normal, lamp.beacon.offset_m)
        bvis = disc_visibility(
            bc, lamp.normal, lamp.beacon.diameter_m, pose, cam, cam.width, cam.height, margin_px
        )
        if bvis == "full":
            be = image_ellipse(bc, lamp.normal, lamp.beacon.diameter_m, pose, cam)
            beacon_px = be.center_px
    reading = None
    pd = _pd_pose(pose, cam)
    if pd is not None and lamp.rss_model is not None:
        reading = rss(lamp, pd[0], pd[1], room=room)
    return LampTruth(
        lamp.lamp_id,
        vis,
        (float(uv[0, 0]), float(uv[0, 1])),
        ell,
        beacon_px,
        reading,
    )


# --------------------------------------------------------------------------- writer


@dataclass(frozen=True)
class DatasetSummary:
    """What :func:`generate_dataset` wrote."""

    path: Path
    frames: int
    images: int
    seconds: float
    render_seconds: float


def _xyz(p: Sequence[float] | np.ndarray) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


class _Writer:
    """Shared state of one data-set generation."""

    def __init__(
        self,
        scenario: Scenario,
        out: Path,
        rng: np.random.Generator,
        frames: bool,
        image_format: str,
        jpeg_quality: int,
    ) -> None:
        self.s = scenario
        self.out = out
        self.frames = frames
        self.fmt = "jpg" if image_format in ("jpg", "jpeg") else image_format
        self.quality = jpeg_quality
        # A fifth stream leaves the first four (and so every older data set) unchanged.
        cam_rng, survey_rng, self.frames_rng, self.cal_rng, self.rss_survey_rng = rng.spawn(5)
        nz = scenario.nuisance
        self.nominal = scenario.camera
        self.true_camera = nz.true_camera(scenario.camera, cam_rng)
        self.true_lamps = scenario.lamps
        self.surveyed = tuple(nz.surveyed_lamp(lamp, survey_rng) for lamp in scenario.lamps)
        self.render_seconds = 0.0
        self.images = 0

    # ---------------------------------------------------------------- one observation

    def observe(
        self, spec_pose: Pose, level: int, rng: np.random.Generator
    ) -> tuple[list[dict[str, Any]], list[LampTruth], list[float]]:
        """Observations, true features and signal phases for every lamp of the level.

        Draws from ``rng`` in a fixed order per lamp of the level (whatever is visible): phase
        (1 uniform), centre (2), ellipse (3), beacon (2), signal (2), RSS (1 normal).
        """
        s, nz = self.s, self.s.nuisance
        room = s.rooms.get(level)
        obs: list[dict[str, Any]] = []
        truths: list[LampTruth] = []
        phases: list[float] = []
        for lamp in s.lamps_on_level(level):
            sub = rng.spawn(1)[0]
            phases.append(float(sub.uniform(0.0, waveform_for(lamp.modulation).period_s)))
            t = lamp_truth(lamp, spec_pose, self.true_camera, room)
            if t.visibility == "none":
                continue
            truths.append(t)
            if t.visibility != "full" or t.ellipse is None:
                continue
            center = nz.measure_point(t.ellipse.center_px, sub)
            ell = nz.measure_ellipse(t.ellipse, center, sub)
            beacon = nz.measure_point(t.beacon_px, sub) if t.beacon_px is not None else None
            signal = nz.measure_signal(lamp.modulation, self.true_camera, self.nominal, sub)
            o: dict[str, Any] = {}
            if s.identify_by == "signal" and signal is not None:
                o["signal"] = signal
            else:
                o["lamp_id"] = lamp.lamp_id
            o["center_px"] = center
            if t.ellipse.minor_px >= MIN_ELLIPSE_MINOR_PX:
                o["ellipse"] = ell.to_body()
            if beacon is not None:
                o["beacon_px"] = beacon
            if t.rss is not None:
                o["rss"] = nz.rss_noise.apply(t.rss.total, sub)
            obs.append(o)
        return obs, truths, phases

    def render(
        self, pose: Pose, level: int, phases: list[float], rng: np.random.Generator, name: str
    ) -> str | None:
        if not self.frames:
            return None
        t = time.perf_counter()
        fr = render_frame(
            self.true_camera, pose, self.s.lamps_on_level(level), self.s.render, rng, phases
        )
        data = encode_image(fr.image, self.fmt, self.quality)  # type: ignore[arg-type]
        rel = f"frames/{name}.{self.fmt}"
        (self.out / rel).write_bytes(data)
        self.render_seconds += time.perf_counter() - t
        self.images += 1
        return rel

    # ---------------------------------------------------------------- records

    def frame_record(self, i: int, spec: PoseSpec, rng: np.random.Generator) -> dict[str, Any]:
        s, nz = self.s, self.s.nuisance
        feat_rng, imu_rng, render_rng = rng.spawn(3)
        frame_id = f"{i:06d}"
        obs, truths, phases = self.observe(spec.pose, spec.level, feat_rng)
        imu = nz.imu_euler(spec.pose, imu_rng)
        request: dict[str, Any] = {
            "building_id": s.building["building_id"],
            "camera_id": self.nominal.camera_id,
            "observations": obs,
            "orientation": {"euler_deg": imu},
            "receiver_height_m": spec.receiver_height_m,
            "algorithm": "auto",
        }
        meta = {k: v for k, v in request.items() if k != "observations"}
        rss_values = [o["rss"] for o in obs if "rss" in o]
        if rss_values:
            meta["rss"] = rss_values[0]
        meta["rolling_axis"] = self.nominal.rolling_axis
        truth = spec.pose.to_body()
        truth["level"] = spec.level
        truth["visible_lamps"] = [t.lamp_id for t in truths if t.visibility == "full"]
        truth["partially_visible_lamps"] = [t.lamp_id for t in truths if t.visibility == "partial"]
        truth["features"] = [t.to_body() for t in truths if t.visibility == "full"]
        pd = _pd_pose(spec.pose, self.true_camera)
        if pd is not None:
            truth["pd_position"] = _xyz(pd[0])
        lamp_ids = [lamp.lamp_id for lamp in s.lamps_on_level(spec.level)]
        truth["signal_phase_s"] = dict(zip(lamp_ids, phases, strict=True))
        truth.update(dict(spec.extra))
        file = self.render(spec.pose, spec.level, phases, render_rng, frame_id)
        return {
            "frame_id": frame_id,
            "file": file,
            "condition": dict(spec.condition),
            "truth": truth,
            "request": request,
            "meta": meta,
        }

    def calibration_record(
        self, k: int, cal: CalibrationSpec, rng: np.random.Generator
    ) -> dict[str, Any]:
        lamp = next(lp for lp in self.s.lamps if lp.lamp_id == cal.lamp_id)
        refs: list[dict[str, Any]] = []
        files: list[str | None] = []
        truths: list[dict[str, Any]] = []
        for j, pose in enumerate(cal.poses):
            r_feat, r_render = rng.spawn(2)
            t = lamp_truth(lamp, pose, self.true_camera)
            if t.ellipse is None or t.beacon_px is None:
                raise ValueError(f"calibration pose {j + 1} does not see lamp and beacon")
            sub = r_feat.spawn(1)[0]
            phase = float(sub.uniform(0.0, waveform_for(lamp.modulation).period_s))
            refs.append(
                {
                    "receiver_position": _xyz(pose.position),
                    "center_px": self.s.nuisance.measure_point(t.ellipse.center_px, sub),
                    "beacon_px": self.s.nuisance.measure_point(t.beacon_px, sub),
                }
            )
            truths.append({**pose.to_body(), "features": [t.to_body()]})
            level_lamps = self.s.lamps_on_level(cal.level)
            phases = [phase if lp.lamp_id == lamp.lamp_id else 0.0 for lp in level_lamps]
            files.append(self.render(pose, cal.level, phases, r_render, f"cal-{k}-{j + 1}"))
        return {
            "lamp_id": cal.lamp_id,
            "vertical_distance_m": cal.vertical_distance_m,
            "condition": dict(cal.condition),
            "references": refs,
            "files": files,
            "truth": truths,
        }

    def rss_survey_rows(self) -> dict[str, list[dict[str, Any]]] | None:
        """The scenario's RSS survey as ``rss-model:fit`` rows: true lamps, NLoS from the
        level's room, the photodiode facing up, the scenario's reading noise."""
        if not self.s.rss_survey:
            return None
        noise = self.s.nuisance.rss_noise
        rng = self.rss_survey_rng
        true = {lamp.lamp_id: lamp for lamp in self.true_lamps}
        out: dict[str, list[dict[str, Any]]] = {}
        for lamp_id, points in self.s.rss_survey.items():
            lamp = true[lamp_id]
            room = self.s.rooms.get(lamp.level)
            rows = []
            for x, y, z in points:
                reading = rss(lamp, np.array([x, y, z]), np.array([0.0, 0.0, 1.0]), room=room)
                rows.append(
                    {
                        "position": {"x": float(x), "y": float(y), "z": float(z)},
                        "rss": float(noise.apply(reading.total, rng)),
                    }
                )
            out[lamp_id] = rows
        return out

    def scenario_json(
        self, seed: int | None, calibrations: list[dict[str, Any]], n_frames: int
    ) -> dict[str, Any]:
        s = self.s
        cal = None
        if calibrations:
            c0 = calibrations[0]
            cal = {"lamp_id": c0["lamp_id"], "references": c0["references"]}
        return {
            "format": FORMAT,
            "name": s.name,
            "title": s.title,
            "seed": seed,
            "created_by": "onelamp simulate",
            "building": dict(s.building),
            "levels": [dict(lv) for lv in s.levels],
            "lamps": [lamp.to_body() for lamp in self.surveyed],
            "camera": self.nominal.to_body(),
            "true_camera": self.true_camera.to_body(),
            "true_lamps": [lamp.to_body() for lamp in self.true_lamps],
            "calibration": cal,
            "calibrations": calibrations,
            "nuisance": s.nuisance.to_dict(),
            "render": {
                **asdict(s.render),
                "frames": self.frames,
                "image_format": self.fmt if self.frames else None,
                "jpeg_quality": self.quality if self.frames and self.fmt == "jpg" else None,
            },
            "rooms": {str(k): r.to_body() for k, r in s.rooms.items()} or None,
            "rss_survey": self.rss_survey_rows(),
            "identify_by": s.identify_by,
            "paper": copy.deepcopy(dict(s.paper)) if s.paper is not None else None,
            "algorithms": list(s.algorithms),
            "frame_count": n_frames,
            "notes": list(s.notes),
        }


def generate_dataset(
    scenario: Scenario,
    out: str | os.PathLike[str],
    rng: np.random.Generator,
    *,
    seed: int | None = None,
    frames: bool = True,
    image_format: Literal["jpg", "png"] = "jpg",
    jpeg_quality: int = 90,
    limit: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DatasetSummary:
    """Simulate ``scenario`` into directory ``out``.

    Parameters
    ----------
    scenario : Scenario
        From :func:`client.sim.scenarios.build_scenario`.
    out : path
        Output directory (created; existing ``truth.jsonl`` is replaced).
    rng : numpy.random.Generator
        Source of all nuisance and noise.
    seed : int, optional
        Recorded in ``scenario.json``.
    frames : bool
        Render and write images into ``frames/``.
    image_format : {"jpg", "png"}
    jpeg_quality : int
    limit : int, optional
        Write only the first ``limit`` poses (the same ones the full set starts with).
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.

    Returns
    -------
    DatasetSummary
    """
    t_start = time.perf_counter()
    root = Path(out)
    frames_dir = root / "frames"
    frames_dir.mkdir(parents=True, exist_ok=True)
    for old in frames_dir.iterdir():  # images of an earlier run into the same directory
        if old.suffix in (".jpg", ".png") and (old.stem.isdigit() or old.stem.startswith("cal-")):
            old.unlink()
    w = _Writer(scenario, root, rng, frames, image_format, jpeg_quality)
    poses = scenario.poses
    frame_rngs = w.frames_rng.spawn(len(poses))
    cal_rngs = w.cal_rng.spawn(len(scenario.calibrations))
    n = len(poses) if limit is None else max(0, min(limit, len(poses)))
    calibrations = [
        w.calibration_record(k, cal, r)
        for k, (cal, r) in enumerate(zip(scenario.calibrations, cal_rngs, strict=True))
    ]
    tmp = root / "truth.jsonl.tmp"
    with tmp.open("w", encoding="utf-8") as fh:
        for i in range(n):
            rec = w.frame_record(i, poses[i], frame_rngs[i])
            fh.write(json.dumps(rec, separators=(",", ":"), allow_nan=False) + "\n")
            if progress is not None:
                progress(i + 1, n)
    tmp.replace(root / "truth.jsonl")
    (root / "scenario.json").write_text(
        json.dumps(w.scenario_json(seed, calibrations, n), indent=2, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    return DatasetSummary(root, n, w.images, time.perf_counter() - t_start, w.render_seconds)


@dataclass(frozen=True)
class SimulationPlan:
    """What :func:`simulate` will write, known before it starts.

    Attributes
    ----------
    frames : int
        Lines of ``truth.jsonl``.
    images : int
        Image files (frames and calibration references; 0 without frames).
    width, height : int
        Image size in pixels.
    estimated_bytes : int
        Images (one background frame of the camera encoded alike, times ``images``) plus
        ``truth.jsonl``; lamps add a little to each image.
    """

    frames: int
    images: int
    width: int
    height: int
    estimated_bytes: int


# truth.jsonl holds about this much per frame (features, truth, request bodies).
_TRUTH_BYTES_PER_FRAME = 2_000


def plan_simulation(
    name: str,
    seed: int = 0,
    *,
    frames: bool = True,
    image_format: Literal["jpg", "png"] = "jpg",
    jpeg_quality: int = 90,
    limit: int | None = None,
) -> SimulationPlan:
    """How many frames and images :func:`simulate` with the same arguments writes, and about
    how many bytes, so a command can say so before it starts.

    Parameters
    ----------
    name, seed, frames, image_format, jpeg_quality, limit
        As for :func:`simulate`.

    Returns
    -------
    SimulationPlan
    """
    layout_rng, _ = np.random.default_rng(seed).spawn(2)
    scenario = build_scenario(name, layout_rng)
    n = len(scenario.poses) if limit is None else max(0, min(limit, len(scenario.poses)))
    cam = scenario.camera
    images = n + sum(len(c.poses) for c in scenario.calibrations) if frames else 0
    per_image = 0
    if images:
        # A frame with no lamp in it: the noisy background that most of every image is.
        empty = render_frame(
            cam, Pose((0.0, 0.0, 0.0)), [], scenario.render, np.random.default_rng(0)
        )
        per_image = len(encode_image(empty.image, image_format, jpeg_quality))
    return SimulationPlan(
        n, images, cam.width, cam.height, images * per_image + n * _TRUTH_BYTES_PER_FRAME
    )


def simulate(
    name: str,
    out: str | os.PathLike[str],
    seed: int = 0,
    *,
    frames: bool = True,
    image_format: Literal["jpg", "png"] = "jpg",
    jpeg_quality: int = 90,
    limit: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DatasetSummary:
    """Build scenario ``name`` and write its data set; everything follows from ``seed``."""
    rng = np.random.default_rng(seed)
    layout_rng, data_rng = rng.spawn(2)
    scenario = build_scenario(name, layout_rng)
    return generate_dataset(
        scenario,
        out,
        data_rng,
        seed=seed,
        frames=frames,
        image_format=image_format,
        jpeg_quality=jpeg_quality,
        limit=limit,
        progress=progress,
    )


# --------------------------------------------------------------------------- reader


def condition_key(condition: Mapping[str, Any], keys: Sequence[str] | None = None) -> str:
    """Group key of a condition: ``"k1=v1,k2=v2"`` over ``keys`` (default: all, sorted);
    ``"all"`` when there are none. Matches the keys of ``scenario.json`` ``paper.conditions``."""
    ks = sorted(condition) if keys is None else list(keys)
    parts = [f"{k}={condition[k]}" for k in ks if k in condition]
    return ",".join(parts) if parts else "all"


@dataclass(frozen=True, eq=False)
class FrameRecord:
    """One line of ``truth.jsonl``.

    Missing parts (captured data may have no truth orientation, no request, no image) are
    ``None``; ``raw`` keeps the whole line.
    """

    frame_id: str
    file: str | None
    condition: Mapping[str, Any]
    truth: Mapping[str, Any] | None
    request: Mapping[str, Any] | None
    meta: Mapping[str, Any] | None
    root: Path
    raw: Mapping[str, Any] = field(repr=False)

    @property
    def path(self) -> Path | None:
        """Absolute path of the image, if there is one."""
        return None if not self.file else self.root / self.file

    @property
    def position(self) -> np.ndarray | None:
        """True position ``(3,)``, metres, when known."""
        p = (self.truth or {}).get("position")
        if not p:
            return None
        return np.array([p["x"], p["y"], p.get("z", math.nan)], dtype=float)

    @property
    def quaternion(self) -> np.ndarray | None:
        """True orientation ``[w, x, y, z]``, when known."""
        q = (self.truth or {}).get("quaternion")
        return None if q is None else np.asarray(q, dtype=float)

    def request_body(self) -> dict[str, Any]:
        """A deep copy of the ``POST /v1/locate`` body (safe to modify)."""
        if self.request is None:
            raise ValueError(f"frame {self.frame_id} has no request")
        return copy.deepcopy(dict(self.request))

    def meta_body(self) -> dict[str, Any]:
        """A deep copy of the ``POST /v1/locate/frame`` meta."""
        if self.meta is not None:
            return copy.deepcopy(dict(self.meta))
        if self.request is not None:
            return {k: copy.deepcopy(v) for k, v in self.request.items() if k != "observations"}
        raise ValueError(f"frame {self.frame_id} has no meta")

    def read_image(self) -> np.ndarray | None:
        """The image decoded to grey ``uint8``, if there is one."""
        import cv2

        p = self.path
        if p is None:
            return None
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f"cannot decode {p}")
        return img

    @classmethod
    def from_json(cls, d: Mapping[str, Any], root: Path, line: int = 0) -> FrameRecord:
        """Parse one ``truth.jsonl`` object."""
        fid = d.get("frame_id")
        return cls(
            frame_id=str(fid) if fid is not None else f"{line:06d}",
            file=d.get("file"),
            condition=d.get("condition") or {},
            truth=d.get("truth"),
            request=d.get("request"),
            meta=d.get("meta"),
            root=root,
            raw=d,
        )


@dataclass(frozen=True, eq=False)
class Dataset:
    """A data set on disk: ``scenario.json`` and the ``truth.jsonl`` records."""

    root: Path
    scenario: Mapping[str, Any]
    frames: tuple[FrameRecord, ...]

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self) -> Iterator[FrameRecord]:
        return iter(self.frames)

    @property
    def name(self) -> str:
        """Scenario name (the directory name when absent)."""
        return str(self.scenario.get("name") or self.root.name)

    @property
    def building_id(self) -> str | None:
        """The building's id."""
        b = self.scenario.get("building") or {}
        return b.get("building_id")

    @property
    def camera(self) -> Camera | None:
        """The nominal camera profile."""
        c = self.scenario.get("camera")
        return Camera.from_body(c) if c else None

    @property
    def true_camera(self) -> Camera | None:
        """The camera that took the frames, when known."""
        c = self.scenario.get("true_camera")
        return Camera.from_body(c) if c else None

    @property
    def lamps(self) -> list[Lamp]:
        """Surveyed lamps."""
        return [Lamp.from_body(b) for b in self.scenario.get("lamps") or []]

    @property
    def true_lamps(self) -> list[Lamp]:
        """True lamps (empty when unknown)."""
        return [Lamp.from_body(b) for b in self.scenario.get("true_lamps") or []]

    @property
    def paper(self) -> Mapping[str, Any] | None:
        """The paper's reported figures."""
        return self.scenario.get("paper")

    @property
    def calibration(self) -> Mapping[str, Any] | None:
        """Chen-style calibration references (``{"lamp_id", "references"}``) or ``None``."""
        return self.scenario.get("calibration")

    def groups(self, keys: Sequence[str] | None = None) -> dict[str, list[FrameRecord]]:
        """Frames grouped by :func:`condition_key` (default keys: the paper's ``group_by``)."""
        if keys is None and self.paper is not None and "group_by" in self.paper:
            keys = list(self.paper["group_by"])
        out: dict[str, list[FrameRecord]] = {}
        for f in self.frames:
            out.setdefault(condition_key(f.condition, keys), []).append(f)
        return out


def iter_frames(path: str | os.PathLike[str]) -> Iterator[FrameRecord]:
    """Stream the records of ``truth.jsonl`` (``path`` is the data-set directory)."""
    root = Path(path)
    with (root / "truth.jsonl").open(encoding="utf-8") as fh:
        for i, line in enumerate(fh):
            line = line.strip()
            if not line:
                continue
            yield FrameRecord.from_json(json.loads(line), root, i)


def load_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Read a data set directory (simulated or captured).

    Raises
    ------
    FileNotFoundError
        When ``truth.jsonl`` is missing.
    ValueError
        When ``scenario.json`` names another format.
    """
    root = Path(path)
    sj = root / "scenario.json"
    scenario: dict[str, Any] = json.loads(sj.read_text(encoding="utf-8")) if sj.exists() else {}
    fmt = scenario.get("format")
    if fmt is not None and not str(fmt).startswith("onelamp-dataset/"):
        raise ValueError(f"{sj}: unknown format {fmt!r}")
    return Dataset(root, scenario, tuple(iter_frames(root)))
