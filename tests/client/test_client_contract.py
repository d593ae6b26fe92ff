"""The client's response models against ``openapi.yaml``: every field the server can send is
modelled, with the same JSON type, nullability and required-ness.

Required-ness and null: the client never requires a field the server may leave out and takes
null wherever the server may send it; a pure response model (``ResponseModel``) also requires
what the server always sends and refuses null where the server never sends it. A ``Resource``
is also a body the client builds by hand, so the fields the server owns may stay optional
(default null) there; so may a problem's (``Problem``, ``ProblemError``), which may come from a
proxy in front of the server or be the client's own fallback (``client/errors.py``).

Every answer model of the client is checked: a ``ResponseModel`` or ``Resource`` of
``client/models.py`` that no route of :data:`ROUTES` answers with (at the top or nested) fails
:func:`test_every_answer_model_of_the_client_is_checked`. A free-form object of the server's (``dict[str, Any]``) is matched by any
object model of the client's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml
from pydantic import BaseModel

import client.models
from client.models import (
    ALGORITHM_CHOICES,
    ALGORITHMS,
    ApiKey,
    Building,
    Calibration,
    Camera,
    CreatedKey,
    DeviceErased,
    GeoreferenceResult,
    GeoreferenceTestResult,
    ImportReport,
    IntrinsicsCalibration,
    Lamp,
    Level,
    LocateResponse,
    Page,
    Problem,
    Reference,
    Resource,
    ResponseModel,
    RowTimeCalibration,
    RssFitReport,
    SurveyCheck,
    Track,
    TrackDetail,
    TrackEpochResult,
)

ROOT = Path(__file__).resolve().parents[2]
SPEC = yaml.safe_load((ROOT / "openapi.yaml").read_text())

# (method, path) -> the client model its 2xx JSON answer is parsed into.
ROUTES: dict[tuple[str, str], type[BaseModel]] = {
    ("post", "/v1/locate"): LocateResponse,
    ("post", "/v1/locate/frame"): LocateResponse,
    ("post", "/v1/buildings"): Building,
    ("get", "/v1/buildings"): Page[Building],
    ("get", "/v1/buildings/{building_id}"): Building,
    ("patch", "/v1/buildings/{building_id}"): Building,
    ("post", "/v1/buildings/{building_id}/levels"): Level,
    ("get", "/v1/buildings/{building_id}/levels"): Page[Level],
    ("get", "/v1/buildings/{building_id}/levels/{ordinal}"): Level,
    ("patch", "/v1/buildings/{building_id}/levels/{ordinal}"): Level,
    ("post", "/v1/buildings/{building_id}/lamps"): Lamp,
    ("get", "/v1/buildings/{building_id}/lamps"): Page[Lamp],
    ("post", "/v1/buildings/{building_id}/lamps:import"): ImportReport,
    ("get", "/v1/buildings/{building_id}/lamps/{lamp_id}"): Lamp,
    ("put", "/v1/buildings/{building_id}/lamps/{lamp_id}"): Lamp,
    ("patch", "/v1/buildings/{building_id}/lamps/{lamp_id}"): Lamp,
    ("post", "/v1/cameras"): Camera,
    ("get", "/v1/cameras"): Page[Camera],
    ("get", "/v1/cameras/{camera_id}"): Camera,
    ("put", "/v1/cameras/{camera_id}"): Camera,
    ("post", "/v1/buildings/{building_id}/lamps/{lamp_id}/references"): Reference,
    ("get", "/v1/buildings/{building_id}/lamps/{lamp_id}/references"): Page[Reference],
    ("post", "/v1/calibrations"): Calibration,
    ("get", "/v1/calibrations"): Page[Calibration],
    ("post", "/v1/keys"): CreatedKey,
    ("get", "/v1/keys"): Page[ApiKey],
    ("get", "/v1/buildings/{building_id}/survey:check"): SurveyCheck,
    ("put", "/v1/buildings/{building_id}/georeference"): GeoreferenceResult,
    ("post", "/v1/buildings/{building_id}/georeference:test"): GeoreferenceTestResult,
    ("post", "/v1/buildings/{building_id}/lamps/{lamp_id}/rss-model:fit"): RssFitReport,
    ("post", "/v1/cameras/{camera_id}/intrinsics:calibrate"): IntrinsicsCalibration,
    ("post", "/v1/cameras/{camera_id}/row-time:calibrate"): RowTimeCalibration,
    ("delete", "/v1/devices/{device_id}/fixes"): DeviceErased,
    ("post", "/v1/tracks"): Track,
    ("post", "/v1/tracks/{track_id}/epochs"): TrackEpochResult,
    ("post", "/v1/tracks/{track_id}/epochs:frames"): TrackEpochResult,
    ("get", "/v1/tracks/{track_id}"): TrackDetail,
}


class _Side:
    """One JSON Schema document and how its ``$ref`` s resolve."""

    def __init__(self, defs: dict[str, Any], prefix: str) -> None:
        self.defs, self.prefix = defs, prefix

    def resolve(self, schema: dict[str, Any]) -> dict[str, Any]:
        while "$ref" in schema:
            schema = self.defs[schema["$ref"].removeprefix(self.prefix)]
        return schema

    def split_null(self, schema: dict[str, Any]) -> tuple[bool, list[dict[str, Any]]]:
        """Whether null is allowed, and the non-null alternatives."""
        schema = self.resolve(schema)
        members = schema.get("anyOf") or schema.get("oneOf")
        if members is None:
            if schema.get("type") == "null":
                return True, []
            return False, [schema]
        out: list[dict[str, Any]] = []
        nullable = False
        for member in members:
            null, rest = self.split_null(member)
            nullable |= null
            out.extend(rest)
        return nullable, out


def _kind(schema: dict[str, Any]) -> str:
    if "properties" in schema:
        return "object"
    if "const" in schema:
        return {str: "string", int: "integer", float: "number"}[type(schema["const"])]
    return str(schema.get("type", "any"))


def _items(schema: dict[str, Any]) -> list[dict[str, Any]]:
    # A client tuple (prefixItems) stands for the server's array of its item type.
    return schema.get("prefixItems") or [schema.get("items", {})]


def _free_form(schema: dict[str, Any]) -> bool:
    return (
        _kind(schema) == "object"
        and not schema.get("properties")
        and (schema.get("additionalProperties", True) is True)
    )


def _compare(
    s: dict[str, Any],
    c: dict[str, Any],
    server: _Side,
    client: _Side,
    where: str,
    lenient: bool = False,
) -> list[str]:
    s_null, s_alts = server.split_null(s)
    c_null, c_alts = client.split_null(c)
    errors = []
    if s_null and not c_null:
        errors.append(f"{where}: the server may send null, the client refuses it")
    if c_null and not s_null and not lenient:
        errors.append(f"{where}: the client takes null, the server never sends it")
    s_kinds = sorted({_kind(a) for a in s_alts})
    c_kinds = sorted({_kind(a) for a in c_alts})
    if "any" in c_kinds:  # the client takes whatever comes (Any)
        return errors
    if s_kinds != c_kinds:
        return [*errors, f"{where}: server type {s_kinds}, client type {c_kinds}"]
    if len(s_alts) == 1 and _free_form(s_alts[0]):
        return errors
    if len(s_alts) != 1:  # a union (modulation, rss_model, loc[]): match by kind and shape
        for sa in s_alts:
            keys = set(sa.get("properties", {}))
            ca = next(
                (
                    a
                    for a in c_alts
                    if _kind(a) == _kind(sa) and set(a.get("properties", {})) >= keys
                ),
                None,
            )
            if ca is None:
                errors.append(f"{where}: no client alternative has {sorted(keys)}")
            else:
                errors += _compare(sa, ca, server, client, where)
        return errors
    sa, ca = s_alts[0], c_alts[0]
    if s_kinds == ["array"]:
        for si in _items(sa):
            for ci in _items(ca):
                errors += _compare(si, ci, server, client, f"{where}[]")
    elif s_kinds == ["object"]:
        errors += _compare_object(sa, ca, server, client, where)
    return errors


def _compare_object(
    s: dict[str, Any], c: dict[str, Any], server: _Side, client: _Side, where: str
) -> list[str]:
    s_props, c_props = s.get("properties", {}), c.get("properties", {})
    if not s_props:  # a map: compare its values
        if isinstance(s.get("additionalProperties"), dict) and c_props == {}:
            c_values = c.get("additionalProperties")
            if isinstance(c_values, dict):
                return _compare(s["additionalProperties"], c_values, server, client, f"{where}{{}}")
        return []
    s_req, c_req = set(s.get("required", [])), set(c.get("required", []))
    resource = c.get("title") in _RESOURCE_TITLES
    errors = []
    for name, sub in s_props.items():
        if name not in c_props:
            errors.append(f"{where}.{name}: sent by the server, not modelled by the client")
            continue
        if name in c_req and name not in s_req:
            errors.append(f"{where}.{name}: the server may leave it out, the client requires it")
        if name in s_req and name not in c_req and not resource:
            errors.append(f"{where}.{name}: the server always sends it, the client has a default")
        errors += _compare(sub, c_props[name], server, client, f"{where}.{name}", resource)
    for name in c_req - set(s_props):
        errors.append(f"{where}.{name}: required by the client, never sent by the server")
    return errors


def _resource_titles() -> set[str]:
    out, todo = set(), [Resource]
    while todo:
        cls = todo.pop()
        out.add(cls.__name__)
        todo.extend(cls.__subclasses__())
    return out


# Models whose server-owned fields may stay optional: the resources, and the problem document.
_RESOURCE_TITLES = _resource_titles() | {"Problem", "ProblemError"}

# The bases of the answer models, never an answer themselves.
_BASES = {"Resource", "ResponseModel", "TaggedResponse", "_Stored"}


@pytest.mark.parametrize(("method", "path"), sorted(ROUTES))
def test_client_models_match_the_server_answers(method: str, path: str) -> None:
    answers = SPEC["paths"][path][method]["responses"]
    (code,) = [c for c in answers if c.startswith("2")]
    schema = answers[code]["content"]["application/json"]["schema"]
    server = _Side(SPEC["components"]["schemas"], "#/components/schemas/")
    model_schema = ROUTES[(method, path)].model_json_schema(mode="validation")
    client = _Side(model_schema.get("$defs", {}), "#/$defs/")
    errors = _compare(schema, model_schema, server, client, ROUTES[(method, path)].__name__)
    assert not errors, "\n".join(errors)


def test_the_client_problem_matches_the_server_problem() -> None:
    """Every error answer is a ``Problem`` (``application/problem+json``)."""
    server = _Side(SPEC["components"]["schemas"], "#/components/schemas/")
    model_schema = Problem.model_json_schema(mode="validation")
    client = _Side(model_schema.get("$defs", {}), "#/$defs/")
    schema = SPEC["components"]["schemas"]["Problem"]
    errors = _compare(schema, model_schema, server, client, "Problem")
    assert not errors, "\n".join(errors)


def test_every_answer_model_of_the_client_is_checked() -> None:
    """Each answer model of ``client/models.py`` is one of :data:`ROUTES`' models or nested in
    one, so none escapes the comparison above."""
    checked: set[str] = set()
    for model in ROUTES.values():
        checked.add(model.__name__)
        checked |= set(model.model_json_schema(mode="validation").get("$defs", {}))
    answers = {
        name
        for name, obj in vars(client.models).items()
        if isinstance(obj, type)
        and issubclass(obj, ResponseModel | Resource)
        and obj.__module__ == client.models.__name__
    }
    assert answers - _BASES - checked == set()


def test_the_comparison_finds_a_field_the_client_drops() -> None:
    """The check itself: a server field missing from the client model is reported."""
    server = _Side({}, "")
    s = {"type": "object", "properties": {"a": {"type": "string"}, "b": {"type": "integer"}},
         "required": ["a"]}  # fmt: skip
    c = {"type": "object", "properties": {"a": {"type": "string"}}, "required": ["a"]}
    assert _compare(s, c, server, server, "M") == [
        "M.b: sent by the server, not modelled by the client"
    ]
    c_bad = {"type": "object", "properties": {"a": {"type": "integer"}, "b": {"type": "integer"}},
             "required": ["a", "b"]}  # fmt: skip
    assert len(_compare(s, c_bad, server, server, "M")) == 2


def test_algorithm_names_are_the_contracts() -> None:
    request = SPEC["components"]["schemas"]["LocateRequest"]["properties"]["algorithm"]
    assert set(ALGORITHMS) | set(ALGORITHM_CHOICES) == set(request["enum"])
    assert not set(ALGORITHMS) & set(ALGORITHM_CHOICES)
