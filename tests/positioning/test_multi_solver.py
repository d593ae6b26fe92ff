"""The multi-lamp package's pieces (docs/algorithms.md#multi-lamp-solver-structure): the model
is immutable, the start rule ``starts`` and its fallback, and the covariance from the final
Jacobian."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from server.positioning import CameraIntrinsics, InputSigmas, Lamp
from server.positioning.multi import multi_lamp, search
from server.positioning.multi.model import build_model
from server.positioning.multi.search import fit_model
from server.positioning.multi.solve import MAX_ITER
from server.positioning.multi.start import p3p, point_world, rays
from server.positioning.types import Observation

# The lamp centres the frame path found on the two real frames stored turned (Luxapose rig,
# docs/datasets.md), in the sensor's pixel grid; no diameters, no IMU: an exact P3P fit.
CAM = CameraIntrinsics(7712, 4352, 5620.0, 5620.0, 3855.5, 2175.5)
Z = 2.46
FRAME_A = [  # 2014-02-27--18-15-03-62.jpg: f3000, f4000, f3500
    ((3733.983216505525, 1518.871476966531), (0.3556, 0.3683)),
    ((2995.9572692875277, 541.9031873116944), (0.0, 0.0)),
    ((2060.4685292881836, 1379.6162930452774), (-0.3556, 0.3683)),
]
FRAME_B = [  # 2014-02-27--18-16-34-97.jpg: f4000, f3500, f3000
    ((4403.503894676624, 1188.6190442109262), (0.0, 0.0)),
    ((4526.977893362819, 2413.682721399399), (-0.3556, 0.3683)),
    ((5632.501572983814, 1086.7051893445264), (0.3556, 0.3683)),
]
SIG = InputSigmas(pixel_px=0.5)


def _pairs(frame):
    return [(Observation(np.array(px)), Lamp(np.array([*xy, Z]))) for px, xy in frame]


def _exact_roots(frame) -> list[np.ndarray]:
    md = build_model(_pairs(frame), range(3), CAM, None, SIG, True)
    X, px = point_world(md)
    return [C for _, C in p3p(X, rays(md, px))]


def test_the_model_is_immutable():
    md = build_model(_pairs(FRAME_A), range(3), CAM, None, SIG, True)
    with pytest.raises(dataclasses.FrozenInstanceError):
        md.rss_sigma = 1.0  # type: ignore[misc]
    assert (md.n, md.dof, md.n_meas) == (3, 0, 6)
    assert md.inputs_used == {"center_px"}


def test_plausible_starts_give_the_same_pose_when_every_root_converges():
    # Frame A: the root the wide search picks is an exact P3P root; the pruned search finds it
    # without refining the far merged pair.
    wide = multi_lamp(_pairs(FRAME_A), CAM, sigmas=SIG)
    quick = multi_lamp(_pairs(FRAME_A), CAM, sigmas=SIG, starts="plausible")
    assert wide.ok and quick.ok
    assert np.allclose(quick.position, wide.position, atol=1e-9)
    assert np.allclose(quick.R_wc, wide.R_wc, atol=1e-9)
    assert quick.quality_flags == wide.quality_flags
    assert np.allclose(quick.covariance, wide.covariance, rtol=1e-6)


def test_the_wide_search_keeps_an_unconverged_iterate_the_plausible_rule_drops():
    # Frame B: the merged pair's real part reprojects ~100 sigma off; refined, it crawls along
    # the near-singular valley for all MAX_ITER steps and stops short of the exact root, and
    # the facing-angle rule then picks that iterate. With "plausible" the exact roots compete.
    wide = multi_lamp(_pairs(FRAME_B), CAM, sigmas=SIG)
    quick = multi_lamp(_pairs(FRAME_B), CAM, sigmas=SIG, starts="plausible")
    assert wide.diagnostics["iterations"] == MAX_ITER and wide.diagnostics["chi2"] > 1.0
    assert quick.diagnostics["chi2"] < 1e-9 and quick.diagnostics["iterations"] <= 2
    assert min(np.linalg.norm(quick.position - C) for C in _exact_roots(FRAME_B)) < 1e-6
    assert "pose-ambiguous" in quick.quality_flags


def test_p3p_starts_split_off_the_far_merged_pair_only_when_asked():
    md = build_model(_pairs(FRAME_B), range(3), CAM, None, SIG, True)
    kept, rest = search._p3p_starts(md, "plausible")
    assert (len(kept), len(rest)) == (2, 1)
    assert search._p3p_starts(md, "all")[1] == []


def test_ruled_out_starts_are_the_fallback_when_the_plausible_ones_fail(monkeypatch):
    # Make every exact root unacceptable (as if it saw a lamp from behind): the pruned rule must
    # then refine the ruled-out start rather than fail.
    check = search.check_front

    def exact_roots_rejected(md, C, R, dL):
        if min(np.linalg.norm(C - r) for r in _exact_roots(FRAME_B)) < 1e-6:
            raise search.Inconsistent("rejected by the test")
        check(md, C, R, dL)

    monkeypatch.setattr(search, "check_front", exact_roots_rejected)
    md = build_model(_pairs(FRAME_B), range(3), CAM, None, SIG, True)
    fit = fit_model(md, 1e-3, "plausible")
    assert fit.iterations == MAX_ITER  # the merged pair's refinement


def test_a_bad_starts_rule_is_a_failed_estimate():
    est = multi_lamp(_pairs(FRAME_A), CAM, starts="everything")  # type: ignore[arg-type]
    assert not est.ok and "starts" in est.reason


def test_the_covariance_is_the_final_jacobians():
    est = multi_lamp(_pairs(FRAME_A), CAM, sigmas=SIG)
    md = build_model(_pairs(FRAME_A), range(3), CAM, None, SIG, True)
    fit = fit_model(md, 1e-3)
    Ainv = np.linalg.inv(fit.J.T @ fit.J)
    assert np.allclose(est.covariance, Ainv[:3, :3], rtol=1e-9)
    assert np.allclose(est.orientation_covariance, Ainv[3:6, 3:6], rtol=1e-9)


RIG5 = [(-0.3556, -0.3683), (0.3556, -0.3683), (0.3556, 0.3683), (-0.3556, 0.3683), (0.0, 0.0)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_centre_with_its_own_larger_sigma_is_weighed_by_it(seed: int) -> None:
    # Five lamps seen from below with the IMU; the first one's centre is 40 px (15 mm at the
    # lamps, five survey sigmas) off, as a lamp cut by the frame's edge has it. Weighed at the
    # request's 0.5 px it drags the pose; with its own 20 px sigma it barely does.
    from server.positioning.projection import project_points

    rng = np.random.default_rng(seed)
    C = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.3])
    lamps = [Lamp(np.array([*xy, Z])) for xy in RIG5]
    px = [
        project_points(lamp.position, C, np.eye(3), CAM) + rng.normal(0, 0.5, 2) for lamp in lamps
    ]
    a = rng.uniform(0, 2 * np.pi)
    px[0] = px[0] + 40.0 * np.array([np.cos(a), np.sin(a)])

    def solve(sigma: float | None):
        obs = [Observation(p, center_sigma_px=sigma if k == 0 else None) for k, p in enumerate(px)]
        est = multi_lamp(list(zip(obs, lamps, strict=True)), CAM, np.eye(3), sigmas=SIG)
        assert est.ok and "lamps-inconsistent" not in est.quality_flags
        return float(np.linalg.norm(est.position - C)), est.diagnostics["chi2"]

    own_err, own_chi2 = solve(20.0)
    shared_err, shared_chi2 = solve(None)
    assert own_err < 0.5 * shared_err and own_err < 0.006
    assert own_chi2 < 0.5 * shared_chi2
