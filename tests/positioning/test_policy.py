"""The algorithm policy: which algorithms a request tries, in which order."""

import pytest
from vlp_sim import auto_choice

from server.positioning.policy import (
    CHOICES,
    MODES,
    candidates,
    frame_candidates,
    lamp_candidates,
)
from server.positioning.registry import ALGORITHMS, PROJECT_OWN, SINGLE_LAMP_ALGORITHMS

PAPERS = {"beacon-linear", "ellipse-pinhole", "rss-aoa"}


def test_auto_and_all_offer_every_algorithm_in_best_mode_and_the_papers_in_paper_mode():
    everything = candidates("auto", "best", {"orientation", "several_lamps"})
    assert sorted(everything) == sorted(ALGORITHMS) and everything[0] == "multi-lamp"
    assert candidates("all", "best", {"orientation", "several_lamps"}) == everything
    for inputs in ({"orientation"}, {"calibration"}, set()):
        assert set(lamp_candidates("auto", "paper", orientation="orientation" in inputs,
                                   calibration="calibration" in inputs)) == PAPERS  # fmt: skip
        assert set(candidates("auto", "best", inputs)) == SINGLE_LAMP_ALGORITHMS
        assert not set(candidates("auto", "paper", inputs)) & PROJECT_OWN


def test_lamp_order_depends_on_calibration_and_imu():
    assert lamp_candidates("auto", "best", orientation=True, calibration=False) == (
        "fused-range", "conic-pose", "beacon-linear", "ellipse-pinhole", "rss-aoa",
    )  # fmt: skip
    # A calibration measured the camera's optical centre: Chen's map first.
    assert lamp_candidates("auto", "best", orientation=True, calibration=True) == (
        "beacon-linear", "fused-range", "conic-pose", "ellipse-pinhole", "rss-aoa",
    )  # fmt: skip
    # Conic pose without an IMU is poorly conditioned: last.
    assert lamp_candidates("auto", "best", orientation=False, calibration=True) == (
        "beacon-linear", "fused-range", "ellipse-pinhole", "rss-aoa", "conic-pose",
    )  # fmt: skip
    assert lamp_candidates("auto", "paper", orientation=False, calibration=False) == (
        "beacon-linear", "ellipse-pinhole", "rss-aoa",
    )  # fmt: skip


@pytest.mark.parametrize("mode", MODES)
def test_a_named_algorithm_is_its_own_only_candidate(mode):
    for name in SINGLE_LAMP_ALGORITHMS:
        assert lamp_candidates(name, mode, orientation=True, calibration=True) == (name,)
        assert frame_candidates(name, mode, 3) == ()
    assert lamp_candidates("multi-lamp", mode, orientation=True, calibration=True) == ()


def test_the_frame_is_solved_whole_only_with_several_lamps_in_best_mode():
    for requested in (*CHOICES, "multi-lamp"):
        assert frame_candidates(requested, "best", 2) == ("multi-lamp",)
        assert frame_candidates(requested, "best", 1) == ()
        assert frame_candidates(requested, "paper", 5) == ()


def test_auto_answers_with_the_first_candidate_that_has_its_inputs():
    feats = {"center", "ellipse", "diameter", "orientation"}
    assert auto_choice(feats) == "conic-pose"
    assert auto_choice(feats | {"rss", "rss_model"}) == "fused-range"
    assert auto_choice({"center", "beacon", "calibration"}) == "beacon-linear"
    assert auto_choice({"center", "orientation", "rss", "rss_model"}) == "rss-aoa"
    # without an IMU, the calibrated beacon map beats the 6-DoF conic
    both = {"center", "beacon", "beacon_offset", "calibration", "ellipse", "diameter"}
    assert auto_choice(both) == "beacon-linear"
    assert auto_choice(both - {"calibration"}) == "conic-pose"
    assert auto_choice({"center"}) is None
