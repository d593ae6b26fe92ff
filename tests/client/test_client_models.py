"""Request models forbid unknown fields; server answers are read leniently."""

from __future__ import annotations

import pydantic
import pytest

from client.models import (
    Building,
    CalibrationReference,
    Camera,
    FrameMeta,
    ItfModulation,
    Lamp,
    LocateRequest,
    LocateResponse,
    Observation,
    Page,
    Problem,
    PwmModulation,
)
from tests.support.answers import locate_answer


def test_resources_built_by_hand_reject_unknown_fields_at_any_depth(pwm_lamp) -> None:
    with pytest.raises(pydantic.ValidationError, match="diamter_m"):
        Lamp.model_validate({**pwm_lamp, "diamter_m": 0.1})
    with pytest.raises(pydantic.ValidationError, match="w"):
        Lamp.model_validate({**pwm_lamp, "position": {"x": 0, "y": 0, "z": 2, "w": 1}})
    with pytest.raises(pydantic.ValidationError):
        Camera.model_validate(
            {
                "camera_id": "c",
                "width": 1,
                "height": 1,
                "fx": 1,
                "fy": 1,
                "cx": 0,
                "cy": 0,
                "lens": "wide",
            }
        )


def test_server_answers_drop_unknown_fields_at_any_depth(pwm_lamp) -> None:
    lamp = Lamp.from_api(
        {**pwm_lamp, "new": 1, "modulation": {**pwm_lamp["modulation"], "phase_deg": 30}},
        etag='"4"',
    )
    assert lamp.etag == '"4"'
    assert "new" not in lamp.model_dump() and lamp.model_extra == {}
    assert lamp.to_body() == pwm_lamp | {
        "modulation": {"scheme": "pwm", "frequency_hz": 2000.0, "duty": 0.5}
    }


def test_response_only_models_ignore_unknown_fields_even_without_context() -> None:
    answer = locate_answer({"x": 1, "y": 2, "z": 0, "datum": "x"}, "a", new={})
    fix = LocateResponse.model_validate(answer)
    assert fix.position.unit == "m" and fix.estimates == [] and fix.quality_flags == []


def test_request_models_forbid_unknown_fields() -> None:
    with pytest.raises(pydantic.ValidationError):
        Observation(center_px=(1, 2), lamp_id="L", brightness=3)  # type: ignore[call-arg]
    with pytest.raises(pydantic.ValidationError):
        LocateRequest.model_validate(
            {
                "building_id": "b",
                "camera_id": "c",
                "observations": [{"lamp_id": "L", "center_px": [1, 2]}],
                "algo": "x",
            }
        )


def test_modulation_and_rss_model_are_discriminated_unions(pwm_lamp) -> None:
    itf = Lamp.model_validate(
        {**pwm_lamp, "modulation": {"scheme": "itf", "code": "47", "unit_hz": 2e4}}
    )
    assert isinstance(itf.modulation, ItfModulation) and itf.modulation.wide_ratio == 3
    assert isinstance(Lamp.model_validate(pwm_lamp).modulation, PwmModulation)
    with pytest.raises(pydantic.ValidationError):
        Lamp.model_validate({**pwm_lamp, "modulation": {"scheme": "ook", "code": "1"}})
    optical = Lamp.model_validate(
        {
            **pwm_lamp,
            "rss_model": {"form": "optical", "a": 1, "lambertian_order": 1, "receiver_exponent": 1},
        }
    )
    assert optical.rss_model is not None and optical.rss_model.form == "optical"


def test_read_only_fields_and_etag_are_never_sent() -> None:
    answer = {"building_id": "lab", "name": "Lab", "version": 3, "lamp_db_version": "v9"}
    building = Building.from_api({**answer, "created_at": "2026-01-01T00:00:00Z"}, etag='"3"')
    assert building.to_body() == {"building_id": "lab", "name": "Lab"}
    assert "etag" not in building.model_dump()
    assert building.model_dump()["version"] == 3  # still readable, just not sent


def test_observation_needs_a_lamp_id_or_a_signal() -> None:
    with pytest.raises(pydantic.ValidationError, match="lamp_id or signal"):
        Observation(center_px=(1, 2))
    signal = {"scheme": "itf", "code": "47"}
    by_signal = Observation.model_validate({"center_px": [1, 2], "signal": signal})
    assert by_signal.to_body() == {"center_px": [1.0, 2.0], "signal": signal}


def test_locate_inputs_need_a_camera_and_accept_both_orientation_forms() -> None:
    observation = {"lamp_id": "L", "center_px": [1, 2]}
    with pytest.raises(pydantic.ValidationError, match="camera"):
        LocateRequest.model_validate({"building_id": "b", "observations": [observation]})
    with pytest.raises(pydantic.ValidationError):
        LocateRequest.model_validate({"building_id": "b", "camera_id": "c", "observations": []})
    for orientation in ({"quaternion": [1, 0, 0, 0]}, {"euler_deg": {"yaw": 90}}):
        request = LocateRequest.model_validate(
            {
                "building_id": "b",
                "camera_id": "c",
                "observations": [observation],
                "orientation": orientation,
            }
        )
        assert set(request.to_body()["orientation"]) == set(orientation)
    meta = FrameMeta(building_id="b", camera_id="c", rolling_axis="columns", mode="paper")
    assert meta.to_body() == {
        "building_id": "b",
        "camera_id": "c",
        "algorithm": "auto",
        "mode": "paper",
        "rolling_axis": "columns",
    }


def test_calibration_reference_is_features_or_a_stored_reference() -> None:
    features = {
        "receiver_position": {"x": 0, "y": 0, "z": 0},
        "center_px": [1, 2],
        "beacon_px": [3, 4],
    }
    CalibrationReference(reference_id="ref-1")
    CalibrationReference.model_validate(features)
    with pytest.raises(pydantic.ValidationError):
        CalibrationReference(center_px=(1, 2))
    with pytest.raises(pydantic.ValidationError):
        CalibrationReference.model_validate({**features, "reference_id": "r"})


@pytest.mark.parametrize(
    ("type_", "slug"),
    [
        ("/problems/unknown-lamp", "unknown-lamp"),
        ("https://api.example/problems/unknown-lamp", "unknown-lamp"),
        ("about:blank", None),
        ("/problems/a/b", None),
        ("/errors/unknown-lamp", None),
    ],
)
def test_problem_slug(type_: str, slug: str | None) -> None:
    assert Problem(type=type_).slug == slug


def test_page_is_generic() -> None:
    parsed = Page[Building].model_validate(
        {"items": [{"building_id": "b", "name": "B"}], "total": 9}
    )
    assert isinstance(parsed.items[0], Building) and parsed.total == 9
