"""OneLamp positioning: pure numpy/scipy single-lamp pose algorithms (docs/conventions.md,
docs/algorithms.md).

Algorithms (see :mod:`.registry` for what each needs):

* ``beacon-linear``  -- :func:`beacon_linear`, :func:`calibrate_chen` (Chen et al. 2024)
* ``ellipse-pinhole`` -- :func:`ellipse_pinhole` (Cheng et al. 2024)
* ``rss-aoa``        -- :func:`rss_aoa` (Hou et al. 2016)
* ``conic-pose``     -- :func:`conic_pose` (the project's exact conic pose)
* ``fused-range``    -- :func:`fused_range` (size- and RSS-based range of one lamp, fused)
* ``multi-lamp``     -- :func:`multi_lamp` / :func:`solve_multi` (one 6-DoF pose from every lamp
  of a frame)

Every solver returns a :class:`PoseEstimate`; failures are ``ok=False`` with a readable reason,
never exceptions. Give ``sigmas`` to get a propagated covariance, and turn it into an accuracy
radius with :func:`horizontal_radius`.
"""

from .chen import beacon_linear, calibrate_chen, optical_center_candidates
from .cheng import ellipse_pinhole
from .conic import conic_pose
from .fusion import fused_range
from .hou import (
    distance_from_rss,
    hou_device_offset,
    hou_polar_angle,
    lambertian_order_from_half_angle,
    pd_offset_from_hou,
    rss_aoa,
    rss_electrical,
    rss_forward,
    rss_optical,
)
from .multi import multi_lamp
from .projection import (
    conic_from_ellipse,
    disc_conic,
    disc_ellipse,
    distort_points,
    ellipse_from_conic,
    fit_ellipse,
    pixel_ray,
    project_point,
    project_points,
    projected_disc_center,
    undistort_observation,
    undistort_points,
)
from .registry import (
    ALGORITHMS,
    MULTI_LAMP_ALGORITHMS,
    PROJECT_OWN,
    SINGLE_LAMP_ALGORITHMS,
    Requirements,
    available_inputs,
    available_inputs_multi,
    missing_inputs,
    requirements,
    solve,
    solve_multi,
)
from .rotations import (
    R_from_euler,
    R_from_euler_deg,
    R_from_quaternion,
    euler_from_R,
    heading_from_R,
    perturb_world,
    quaternion_from_R,
    tilt_angle,
    tilt_from_R,
    tilt_matrix,
    with_yaw,
)
from .types import (
    CameraIntrinsics,
    ChenCalibration,
    ChenReference,
    Ellipse,
    InputSigmas,
    Lamp,
    Observation,
    PoseEstimate,
    RssModel,
)
from .uncertainty import horizontal_radius, numerical_jacobian, propagate

__all__ = [
    "ALGORITHMS",
    "MULTI_LAMP_ALGORITHMS",
    "PROJECT_OWN",
    "SINGLE_LAMP_ALGORITHMS",
    "CameraIntrinsics",
    "ChenCalibration",
    "ChenReference",
    "Ellipse",
    "InputSigmas",
    "Lamp",
    "Observation",
    "PoseEstimate",
    "R_from_euler",
    "R_from_euler_deg",
    "R_from_quaternion",
    "Requirements",
    "RssModel",
    "available_inputs",
    "available_inputs_multi",
    "beacon_linear",
    "calibrate_chen",
    "conic_from_ellipse",
    "conic_pose",
    "disc_conic",
    "disc_ellipse",
    "distance_from_rss",
    "distort_points",
    "ellipse_from_conic",
    "ellipse_pinhole",
    "euler_from_R",
    "fit_ellipse",
    "fused_range",
    "heading_from_R",
    "horizontal_radius",
    "hou_device_offset",
    "hou_polar_angle",
    "lambertian_order_from_half_angle",
    "missing_inputs",
    "multi_lamp",
    "numerical_jacobian",
    "optical_center_candidates",
    "pd_offset_from_hou",
    "perturb_world",
    "pixel_ray",
    "project_point",
    "project_points",
    "projected_disc_center",
    "propagate",
    "quaternion_from_R",
    "requirements",
    "rss_aoa",
    "rss_electrical",
    "rss_forward",
    "rss_optical",
    "solve",
    "solve_multi",
    "tilt_angle",
    "tilt_from_R",
    "tilt_matrix",
    "undistort_observation",
    "undistort_points",
    "with_yaw",
]
