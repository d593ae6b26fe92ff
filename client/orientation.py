"""Phone attitude (Android rotation vector, iOS CMAttitude) → the contract's orientation ``R_wc``.

The contract (docs/conventions.md#orientation) wants ``R_wc``, taking camera-frame vectors to
world-frame vectors, where the **camera frame** is OpenCV's for *the image whose pixels the request
describes* (x along image rows, +u; y down the image, +v; z out of the lens) and the **world
frame** is the building's (x east, y north, z up, unless the building is rotated from north).

Phones report the attitude of the **device frame** D, the same on Android and iOS: with the
phone in its natural portrait orientation and the screen towards you, x to the right, y up the
screen, z out of the screen. So

    R_wc = R_building←ENU · R_true←magnetic · R_ENU←reference · R_reference←device · R_device←camera

and everything specific to a camera is in ``R_device←camera`` (:func:`camera_to_device`).

Camera-from-device, and the assumptions behind it
-------------------------------------------------
1. *Upright portrait image.* For the rear camera, which looks out of the back (−z_D), the
   image seen upright on the screen in portrait has image-right = +x_D and image-down = −y_D,
   so ``R_DC = diag(1, −1, −1)``. For the front camera, which looks out of the screen (+z_D),
   the upright **unmirrored** image has image-down = −y_D and, to stay right-handed,
   image-right = −x_D (the scene's right is the user's left), so ``R_DC = diag(−1, −1, 1)``.
   Selfie previews and many saved selfies are *mirrored*; a mirrored image is not a rotation
   of the scene and no ``R_wc`` describes it: flip it back (``u → width − 1 − u``) first.
2. *Sensor readout.* Sensors are mounted landscape. ``sensor_orientation_deg`` is Android's
   ``CameraCharacteristics.SENSOR_ORIENTATION``: the clockwise angle through which the sensor
   image must be turned to be upright in portrait. It is 90 for nearly every rear camera
   (the sensor's top edge lies along the device's right edge) and 270 for nearly every front
   camera; these are the defaults. iOS delivers raw buffers in the equivalent of
   ``AVCaptureVideoOrientation.landscapeRight`` for both cameras, which is the same as 90 (rear)
   and 270 (front). Rows of the sensor image are the rolling-shutter rows, and a camera
   profile's ``width × height`` (e.g. 4160 × 3120) describes this sensor image.
3. *The image the request describes* is, by default, the sensor image
   (``image_rotation_deg=0``). If the app turned the image before measuring pixels (or sends
   a JPEG the decoder turns by its EXIF orientation), pass the clockwise angle it was turned
   by; :func:`upright_image_rotation_deg` gives it for an image shown upright while the device
   is held at some rotation. Turning an image clockwise by ρ turns the camera frame by
   ``Rz(−ρ)``: ``R_DC(ρ) = R_DC(sensor) · Rz(−ρ)``.

Reference frames
----------------
* Android ``TYPE_ROTATION_VECTOR``: ``[x, y, z, w]`` (``w`` optional, a 5th value — heading
  accuracy — ignored) is the unit quaternion of ``R_world←device`` with world = ENU, y towards
  **magnetic** north: pass ``declination_deg`` (``GeomagneticField.getDeclination()``, east
  positive) for true north. ``TYPE_GAME_ROTATION_VECTOR`` has an arbitrary yaw reference.
* iOS ``CMAttitude`` relative to ``CMAttitudeReferenceFrameX…ZVertical``: the reference
  frame has x towards (true or magnetic) north, z up, hence y west;
  ``R_ENU←reference = Rz(90°)``. ``attitude.quaternion`` rotates device-frame vectors into the
  reference frame (``R_reference←device``). ``attitude.rotationMatrix`` is its transpose: it maps
  reference-frame vectors into the device frame (so ``motion.gravity ≈ −(m13, m23, m33)``;
  check that on your device if in doubt). With the ``XArbitrary…`` frames the yaw is arbitrary.

Building heading
----------------
``building_rotation_deg`` is the azimuth of the building's +y axis, degrees clockwise from
true north seen from above (a compass bearing): 0 means the building frame is ENU, 90 means
building +y points east. ``R_building←ENU = Rz(building_rotation_deg)``.

Every helper returns ``{"quaternion": [w, x, y, z]}`` (``w ≥ 0``), ready for a locate
request's ``orientation``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Literal, TypedDict, Unpack, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

CameraFacing = Literal["rear", "front"]
IosReferenceFrame = Literal[
    "x_arbitrary_z_vertical",
    "x_arbitrary_corrected_z_vertical",
    "x_magnetic_north_z_vertical",
    "x_true_north_z_vertical",
]
Matrix = NDArray[np.float64]

#: Typical ``SENSOR_ORIENTATION`` per camera (see the module notes).
DEFAULT_SENSOR_ORIENTATION_DEG: dict[str, int] = {"rear": 90, "front": 270}

#: ``device_rotation_deg`` (clockwise from portrait, seen from the front) of iOS
#: ``UIDeviceOrientation`` values. ``landscapeLeft`` has the home button / bottom on the right.
IOS_DEVICE_ROTATION_DEG: dict[str, int] = {
    "portrait": 0,
    "landscapeRight": 90,
    "portraitUpsideDown": 180,
    "landscapeLeft": 270,
}

# Upright-portrait image axes (columns x_c, y_c, z_c) in device coordinates.
_UPRIGHT_PORTRAIT_CAMERA_TO_DEVICE: dict[str, Matrix] = {
    "rear": np.diag([1.0, -1.0, -1.0]),
    "front": np.diag([-1.0, -1.0, 1.0]),
}

# iOS "X…ZVertical" reference frames: x north, y west, z up, expressed in ENU.
_ENU_FROM_IOS_REFERENCE = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


class AttitudeOptions(TypedDict, total=False):
    """Keyword options of the platform helpers; see :func:`orientation_from_device_attitude`."""

    camera: CameraFacing
    sensor_orientation_deg: int | None
    image_rotation_deg: int
    declination_deg: float
    building_rotation_deg: float


# --- rotation algebra -------------------------------------------------------------------------


def rotation_about_z(angle_deg: float) -> Matrix:
    """Right-handed rotation by ``angle_deg`` about +z (counter-clockwise seen from +z)."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotation_about_y(angle_deg: float) -> Matrix:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rotation_about_x(angle_deg: float) -> Matrix:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def quaternion_to_matrix(quaternion: Sequence[float]) -> Matrix:
    """Rotation matrix of a quaternion ``[w, x, y, z]`` (normalised first)."""
    q = np.asarray(quaternion, dtype=float)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"not a quaternion [w, x, y, z]: {quaternion!r}")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(rotation: ArrayLike) -> list[float]:
    """Unit quaternion ``[w, x, y, z]`` (``w ≥ 0``) of a rotation matrix.

    Shepperd's method: branch on the largest diagonal term, so no division is near zero.
    """
    r = np.asarray(rotation, dtype=float)
    if r.shape != (3, 3):
        raise ValueError("rotation must be 3×3")
    trace = float(np.trace(r))
    if trace > max(r[0, 0], r[1, 1], r[2, 2]):
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    quaternion = np.asarray(q) / np.linalg.norm(q)
    if quaternion[0] < 0:
        quaternion = -quaternion
    return [float(v) for v in quaternion]


def euler_deg_to_matrix(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> Matrix:
    """The contract's Euler form: ``R_wc = Rz(yaw) · Ry(pitch) · Rx(roll)``, degrees."""
    return rotation_about_z(yaw) @ _rotation_about_y(pitch) @ _rotation_about_x(roll)


def matrix_to_euler_deg(rotation: ArrayLike) -> dict[str, float]:
    """Inverse of :func:`euler_deg_to_matrix` (pitch in [−90°, 90°]; roll 0 at gimbal lock)."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.degrees(math.asin(max(-1.0, min(1.0, -r[2, 0]))))
    if abs(r[2, 0]) < 1.0 - 1e-9:
        yaw = math.degrees(math.atan2(r[1, 0], r[0, 0]))
        roll = math.degrees(math.atan2(r[2, 1], r[2, 2]))
    else:  # looking along ±x: yaw and roll are one degree of freedom
        yaw, roll = math.degrees(math.atan2(-r[0, 1], r[1, 1])), 0.0
    return {"yaw": yaw, "pitch": pitch, "roll": roll}


def orientation_to_matrix(orientation: Mapping[str, object]) -> Matrix:
    """``R_wc`` of a contract orientation (``{"quaternion": …}`` or ``{"euler_deg": …}``)."""
    if "quaternion" in orientation:
        return quaternion_to_matrix(orientation["quaternion"])  # type: ignore[arg-type]
    euler = orientation.get("euler_deg")
    if isinstance(euler, Mapping):
        return euler_deg_to_matrix(**{k: float(v) for k, v in euler.items()})
    raise ValueError("orientation needs 'quaternion' or 'euler_deg'")


# --- camera and device ------------------------------------------------------------------------


def _quarter_turns(angle_deg: int, name: str) -> int:
    if angle_deg % 90:
        raise ValueError(f"{name} must be a multiple of 90°, got {angle_deg}")
    return angle_deg % 360


def camera_to_device(
    camera: CameraFacing = "rear",
    *,
    sensor_orientation_deg: int | None = None,
    image_rotation_deg: int = 0,
) -> Matrix:
    """``R_device←camera``: columns are the image's x, y and optical axes in device coordinates.

    Parameters
    ----------
    camera
        ``"rear"`` (looks out of the back) or ``"front"`` (looks out of the screen).
    sensor_orientation_deg
        Android ``SENSOR_ORIENTATION`` (clockwise turn making the sensor image upright in
        portrait); default 90 for rear, 270 for front.
    image_rotation_deg
        Clockwise turn applied to the sensor image before its pixels were measured; 0 for the
        raw sensor image.
    """
    if camera not in _UPRIGHT_PORTRAIT_CAMERA_TO_DEVICE:
        raise ValueError(f"camera must be 'rear' or 'front', got {camera!r}")
    if sensor_orientation_deg is None:
        sensor_orientation_deg = DEFAULT_SENSOR_ORIENTATION_DEG[camera]
    sensor = _quarter_turns(sensor_orientation_deg, "sensor_orientation_deg")
    turned = _quarter_turns(image_rotation_deg, "image_rotation_deg")
    # Upright portrait = sensor image turned clockwise by `sensor`, so the sensor frame is the
    # upright one turned back; then apply the app's own turn of the image.
    sensor_to_device = _UPRIGHT_PORTRAIT_CAMERA_TO_DEVICE[camera] @ rotation_about_z(sensor)
    return np.rint(sensor_to_device @ rotation_about_z(-turned))


def upright_image_rotation_deg(
    camera: CameraFacing = "rear",
    device_rotation_deg: int = 0,
    *,
    sensor_orientation_deg: int | None = None,
) -> int:
    """Clockwise turn of the sensor image that shows it upright at a device rotation.

    ``device_rotation_deg`` is how far the device is turned clockwise from portrait, seen from
    the screen side: Android's ``OrientationEventListener`` value rounded to 90° (0, 90 = left
    edge up, 180, 270), which is minus ``Display.getRotation()``; for iOS see
    :data:`IOS_DEVICE_ROTATION_DEG`. The front camera sees the device's turn mirrored, hence the
    minus sign (the same rule as Android's JPEG orientation recipe).
    """
    if sensor_orientation_deg is None:
        sensor_orientation_deg = DEFAULT_SENSOR_ORIENTATION_DEG[camera]
    device = _quarter_turns(device_rotation_deg, "device_rotation_deg")
    sign = 1 if camera == "rear" else -1
    return (sensor_orientation_deg + sign * device) % 360


def enu_to_building(building_rotation_deg: float) -> Matrix:
    """``R_building←ENU`` for a building whose +y axis has this compass bearing (°, CW from N)."""
    return rotation_about_z(building_rotation_deg)


def orientation_from_device_attitude(
    world_from_device: ArrayLike,
    *,
    camera: CameraFacing = "rear",
    sensor_orientation_deg: int | None = None,
    image_rotation_deg: int = 0,
    declination_deg: float = 0.0,
    building_rotation_deg: float = 0.0,
) -> dict[str, list[float]]:
    """Contract orientation from ``R_ENU←device`` (y towards the north the sensor uses).

    Parameters
    ----------
    world_from_device
        3×3 rotation taking device-frame vectors to ENU (x east, y north, z up).
    declination_deg
        Magnetic declination, east positive, when the attitude's north is magnetic north.
    building_rotation_deg
        Bearing of the building's +y axis from true north (see :func:`enu_to_building`).
    Other parameters as in :func:`camera_to_device`.
    """
    r_wd = np.asarray(world_from_device, dtype=float)
    if r_wd.shape != (3, 3):
        raise ValueError("world_from_device must be 3×3")
    # Magnetic north lies declination_deg east of true north: turn by −declination about up.
    true_from_magnetic = rotation_about_z(-declination_deg)
    r_wc = (
        enu_to_building(building_rotation_deg)
        @ true_from_magnetic
        @ r_wd
        @ camera_to_device(
            camera,
            sensor_orientation_deg=sensor_orientation_deg,
            image_rotation_deg=image_rotation_deg,
        )
    )
    return {"quaternion": matrix_to_quaternion(r_wc)}


def android_rotation_vector_to_orientation(
    rotation_vector: Sequence[float], **options: Unpack[AttitudeOptions]
) -> dict[str, list[float]]:
    """Contract orientation from Android's ``TYPE_ROTATION_VECTOR`` event values.

    Parameters
    ----------
    rotation_vector
        ``event.values``: ``[x, y, z]``, ``[x, y, z, w]`` or ``[x, y, z, w, heading_accuracy]``
        (device → ENU, y towards magnetic north).
    **options
        ``camera``, ``sensor_orientation_deg``, ``image_rotation_deg``, ``declination_deg``,
        ``building_rotation_deg``, as in :func:`orientation_from_device_attitude`.
    """
    values = [float(v) for v in rotation_vector]
    if len(values) not in (3, 4, 5):
        raise ValueError("rotation_vector has 3, 4 or 5 values")
    x, y, z = values[:3]
    # Old devices omit w; the vector part is then of a unit quaternion with w ≥ 0.
    w = values[3] if len(values) >= 4 else math.sqrt(max(0.0, 1.0 - x * x - y * y - z * z))
    return orientation_from_device_attitude(quaternion_to_matrix([w, x, y, z]), **options)


def ios_attitude_to_orientation(
    quaternion: Mapping[str, float] | Sequence[float] | None = None,
    *,
    rotation_matrix: ArrayLike | None = None,
    reference_frame: IosReferenceFrame = "x_true_north_z_vertical",
    **options: Unpack[AttitudeOptions],
) -> dict[str, list[float]]:
    """Contract orientation from an iOS ``CMAttitude``.

    Parameters
    ----------
    quaternion
        ``attitude.quaternion``: a mapping with ``x, y, z, w`` or a sequence in CMQuaternion's
        field order ``[x, y, z, w]``.
    rotation_matrix
        Instead of ``quaternion``: ``attitude.rotationMatrix`` as rows
        ``[[m11, m12, m13], [m21, m22, m23], [m31, m32, m33]]`` (reference → device).
    reference_frame
        The ``CMAttitudeReferenceFrame`` the updates were started with. For
        ``x_magnetic_north_z_vertical`` pass ``declination_deg`` to reach true north.
    **options
        ``camera``, ``sensor_orientation_deg``, ``image_rotation_deg``, ``declination_deg``,
        ``building_rotation_deg``, as in :func:`orientation_from_device_attitude`.
    """
    if (quaternion is None) == (rotation_matrix is None):
        raise ValueError("give exactly one of quaternion and rotation_matrix")
    if reference_frame not in get_args(IosReferenceFrame):
        raise ValueError(f"unknown reference frame {reference_frame!r}")
    if quaternion is not None:
        if isinstance(quaternion, Mapping):
            x, y, z, w = (float(quaternion[k]) for k in ("x", "y", "z", "w"))
        else:
            x, y, z, w = (float(v) for v in quaternion)
        reference_from_device = quaternion_to_matrix([w, x, y, z])
    else:
        reference_from_device = np.asarray(rotation_matrix, dtype=float).T
    return orientation_from_device_attitude(
        _ENU_FROM_IOS_REFERENCE @ reference_from_device, **options
    )
