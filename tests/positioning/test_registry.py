"""Algorithm registry, requirements, dispatcher, and the package's import hygiene."""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from vlp_sim import (
    CHEN_CAMERA,
    CHEN_LAMP,
    HOU_CAMERA,
    HOU_LAMP,
    chen_references,
    ideal_observation,
    pose,
    tilt_toward,
)

from server.positioning import (
    ALGORITHMS,
    MULTI_LAMP_ALGORITHMS,
    PROJECT_OWN,
    SINGLE_LAMP_ALGORITHMS,
    InputSigmas,
    available_inputs,
    calibrate_chen,
    missing_inputs,
    requirements,
    solve,
)


def test_algorithm_names():
    papers = {"beacon-linear", "ellipse-pinhole", "rss-aoa"}
    assert papers | {"conic-pose", "fused-range", "multi-lamp"} == ALGORITHMS
    assert ALGORITHMS == SINGLE_LAMP_ALGORITHMS | MULTI_LAMP_ALGORITHMS
    assert {"multi-lamp"} == MULTI_LAMP_ALGORITHMS
    assert ALGORITHMS - papers == PROJECT_OWN
    for name in ALGORITHMS:
        req = requirements(name)
        assert req.algorithm == name and req.required
    with pytest.raises(KeyError):
        requirements("nope")


def test_requirements_describe_each_method():
    assert {"center", "beacon", "calibration"} <= requirements("beacon-linear").required
    assert requirements("ellipse-pinhole").required == {"ellipse", "diameter", "orientation"}
    assert requirements("rss-aoa").required == {"center", "orientation", "rss", "rss_model"}
    assert missing_inputs("conic-pose", {"ellipse", "diameter", "orientation"}) == ()
    assert missing_inputs("conic-pose", {"ellipse", "diameter", "beacon", "beacon_offset"}) == ()
    miss = missing_inputs("conic-pose", {"ellipse"})
    assert "diameter" in miss and any("orientation" in m for m in miss)
    assert missing_inputs("rss-aoa", {"center", "orientation"}) == ("rss", "rss_model")


def test_solve_dispatches_every_algorithm_exactly():
    C = np.array([0.3, 0.6, 0.0])
    R = tilt_toward(C, CHEN_LAMP.position, 10.0, 40.0)
    obs = ideal_observation(CHEN_LAMP, CHEN_CAMERA, C, R)
    cal = calibrate_chen(
        chen_references(CHEN_LAMP, CHEN_CAMERA, (0.2, 0.3), (0.8, 0.7)), CHEN_CAMERA, CHEN_LAMP
    )
    have = available_inputs(obs, CHEN_LAMP, calibration=cal, R_wc=R)
    assert {"center", "ellipse", "diameter", "beacon", "calibration", "orientation"} <= have
    for name in ("beacon-linear", "conic-pose"):
        est = solve(name, obs, CHEN_LAMP, CHEN_CAMERA, R_wc=R, calibration=cal)
        assert est.ok and est.algorithm == name
        assert np.linalg.norm(est.position - C) < 1e-3
    level = ideal_observation(CHEN_LAMP, CHEN_CAMERA, C, pose(40.0))
    est = solve("ellipse-pinhole", level, CHEN_LAMP, CHEN_CAMERA, R_wc=pose(40.0))
    assert np.linalg.norm(est.position - C) < 1e-3
    paper = solve("beacon-linear", level, CHEN_LAMP, CHEN_CAMERA, calibration=cal, mode="paper")
    assert paper.mode == "paper" and np.linalg.norm(paper.position - C) < 1e-3
    Ch = np.array([0.2, 0.4, 1.0])
    oh = ideal_observation(HOU_LAMP, HOU_CAMERA, Ch, pose(-91.0), rss=True)
    est = solve("rss-aoa", oh, HOU_LAMP, HOU_CAMERA, R_wc=pose(-91.0), sigmas=InputSigmas())
    assert np.linalg.norm(est.position - Ch) < 1e-3 and est.covariance is not None


def test_solve_reports_insufficient_inputs():
    obs = ideal_observation(CHEN_LAMP, CHEN_CAMERA, np.array([0.3, 0.6, 0.0]), pose(0.0))
    est = solve("rss-aoa", obs, CHEN_LAMP, CHEN_CAMERA)
    assert not est.ok and est.reason.startswith("insufficient inputs")
    assert "rss" in est.reason and "orientation" in est.reason
    est = solve("beacon-linear", replace(obs, beacon_px=None), CHEN_LAMP, CHEN_CAMERA)
    assert not est.ok and "beacon" in est.reason and "calibration" in est.reason
    assert not solve("magic", obs, CHEN_LAMP, CHEN_CAMERA).ok
    assert not solve("conic-pose", obs, CHEN_LAMP, CHEN_CAMERA, mode="x").ok


def test_package_imports_no_web_database_or_settings_layers():
    code = (
        "import sys, server.positioning; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('fastapi', 'sqlalchemy', "
        "'pydantic', 'pydantic_settings', 'starlette') or m == 'server.settings']; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
