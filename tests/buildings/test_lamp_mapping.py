"""The lamp's one mapping (docs/architecture.md#adding-a-lamp-field): a body becomes the row's
columns through ``LampSpec``, the row becomes ``LampOut`` from its attributes and the positioning
model through ``positioning_lamp``; the places a new field must be added agree."""

from __future__ import annotations

import dataclasses
import types
import typing
from datetime import UTC, datetime
from typing import Annotated, Any

import numpy as np
from pydantic import Field, create_model
from sqlalchemy import inspect

from server.api.schemas import Request
from server.buildings import schemas
from server.buildings.domain import LampSpec, cached_lamp, positioning_lamp
from server.buildings.service import assign, new_lamp
from server.db.models import Building, Lamp, Level
from tests.api.bodies import ITF_LAMP, PWM_LAMP

# Columns that are not surveyed: identity, bookkeeping, and the fit's report.
NOT_SURVEYED = {"id", "building_pk", "level_pk", "lamp_id", "version", "created_at", "updated_at"}
NOT_SURVEYED |= {"rss_fit"}


def _row(body: dict[str, Any]) -> Lamp:
    building = Building(id=7, building_id="lab", name="Lab")
    level = Level(id=3, ordinal=body["level"], short_name="G", elevation_m=0.0)
    parsed = schemas.LampCreate.model_validate(body)
    row = new_lamp(building, parsed.lamp_id, parsed.spec(), level)
    row.building, row.id, row.version = building, 11, 1
    row.updated_at = row.created_at = datetime(2026, 1, 1, tzinfo=UTC)
    return row


def test_lamp_spec_holds_every_surveyed_column() -> None:
    columns = {c.key for c in inspect(Lamp).column_attrs} - NOT_SURVEYED
    spec = {f.name for f in dataclasses.fields(LampSpec)} - {"level"}
    assert spec == columns


def test_a_body_round_trips_through_the_row() -> None:
    for body in (PWM_LAMP, ITF_LAMP):
        out = schemas.LampOut.model_validate(_row(body))
        assert out.building_id == "lab" and out.level == body["level"]
        again = schemas.LampCreate.model_validate(out.as_create())
        assert again.spec() == schemas.LampCreate.model_validate(body).spec()


def test_replacing_a_row_overwrites_every_surveyed_column() -> None:
    row = _row(ITF_LAMP)
    assert row.beacon is not None and row.itf_code == "47"
    assign(row, schemas.LampCreate.model_validate(PWM_LAMP).spec(), row.level)
    assert row.beacon is None and row.itf_code is None and row.lambertian_order is None
    assert row.modulation == {"scheme": "pwm", "frequency_hz": 2000, "duty": 0.5}


def test_the_positioning_and_cached_lamps_come_from_the_row() -> None:
    body = {**PWM_LAMP, "beacon": {"offset_m": {"x": 0.05, "y": -0.02}, "diameter_m": 0.03}}
    row = _row(body)
    model = positioning_lamp(row)
    pos = body["position"]
    assert np.allclose(model.position, [pos["x"], pos["y"], pos["z"]])
    assert model.beacon_offset is not None and np.allclose(model.beacon_offset, [0.05, -0.02])
    cached = cached_lamp(row)
    assert cached.model is not None and cached.modulation == row.modulation
    assert cached.level_ordinal == body["level"] and cached.scheme == "pwm"


def _all_optional(name: str, fields_of: type[Request]) -> type[Request]:
    """``fields_of``'s fields, each optional with a null default."""
    fields: dict[str, Any] = {}
    for field_name, info in fields_of.model_fields.items():
        ann = info.annotation
        optional = isinstance(ann, types.UnionType) and type(None) in typing.get_args(ann)
        inner: Any = Annotated[ann, *info.metadata] if info.metadata else ann
        if info.discriminator is not None:
            inner = Annotated[inner, Field(discriminator=info.discriminator)]
        fields[field_name] = (inner if optional else inner | None, None)
    return create_model(name, __base__=Request, **fields)


def test_the_patch_body_offers_every_lamp_field() -> None:
    derived = _all_optional("LampPatch", schemas.LampFields)
    assert schemas.LampPatch.model_json_schema() == derived.model_json_schema()
