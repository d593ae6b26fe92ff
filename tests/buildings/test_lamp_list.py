"""The lamp list answers plain rows (``LampRepository.list_rows``), not ORM objects: its answer
is byte for byte what ``LampOut`` built from the ORM rows gives, page by page, on both
databases."""

from __future__ import annotations

from typing import Any

from pydantic import TypeAdapter
from sqlalchemy import event, inspect

from server.api.schemas import Page
from server.buildings import schemas
from server.db.models import Lamp, LampRow
from server.db.repositories import BuildingRepository, LampRepository
from tests.api.bodies import ITF_LAMP, PWM_LAMP, lamp, make_lab

PAGE = TypeAdapter(Page[schemas.LampOut])
SURVEYED = {"surveyed_by": "Zoë Ø", "surveyed_at": "2026-03-01T09:30:00+02:00"}
# Varied rows: both schemes, beacons, RSS models, surveys, small floats, another level.
LAMPS: list[dict[str, Any]] = [
    *(lamp(lamp_id=f"I-{i:02d}", position={"x": 1e-5 * i, "y": 0.5, "z": 2.0}) for i in range(7)),
    *(
        {**PWM_LAMP, "lamp_id": f"P-{i:02d}", "survey": {**SURVEYED, "position_sigma_m": 0.01}}
        for i in range(5)
    ),
    {**PWM_LAMP, "lamp_id": "Q-1", "level": 1, "normal": [0.0, 1.2e-7, -1.0]},
    {**ITF_LAMP, "lamp_id": "Q-2", "beacon": None, "rss_model": None, "survey": SURVEYED},
]


def _orm_page(client: Any, limit: int, offset: int) -> bytes:
    """The old path's answer: LampOut from the ORM rows, serialised as FastAPI does."""
    with client.app.state.session_factory() as session:
        b = BuildingRepository(session).get("lab")
        assert b is not None
        rows, total = LampRepository(session).list(b, limit=limit, offset=offset)
        items = [schemas.LampOut.model_validate(r) for r in rows]
        return PAGE.dump_json(Page[schemas.LampOut](items=items, total=total), by_alias=True)


def test_the_lamp_list_answers_what_the_orm_rows_give(client: Any) -> None:
    make_lab(client, lamps=(), camera=False)
    r = client.post("/v1/buildings/lab/levels", json={"ordinal": 1, "short_name": "1"})
    assert r.status_code == 201, r.text
    r = client.post("/v1/buildings/lab/lamps:import", json=LAMPS)
    assert r.status_code == 200 and r.json()["created"] == len(LAMPS), r.text
    for limit, offset in ((100, 0), (4, 0), (4, 4), (5, 10), (3, 20)):
        got = client.get("/v1/buildings/lab/lamps", params={"limit": limit, "offset": offset})
        assert got.status_code == 200, got.text
        assert got.content == _orm_page(client, limit, offset)
    page = client.get("/v1/buildings/lab/lamps").json()
    assert page["total"] == len(LAMPS) and len(page["items"]) == len(LAMPS)
    assert {i["level"] for i in page["items"]} == {0, 1}
    assert any(i["survey"] and i["survey"]["surveyed_by"] == "Zoë Ø" for i in page["items"])


def test_the_lamp_list_reads_the_lamps_in_one_statement(client: Any) -> None:
    make_lab(client, lamps=tuple(lamp(lamp_id=f"L-{i}") for i in range(30)), camera=False)
    with client.app.state.session_factory() as session:
        b = BuildingRepository(session).get("lab")
        assert b is not None
        statements: list[str] = []
        engine = session.get_bind()
        listen = lambda *a: statements.append(a[2])  # noqa: E731
        event.listen(engine, "before_cursor_execute", listen)
        try:
            rows, total = LampRepository(session).list_rows(b, limit=100, offset=0)
            [schemas.LampOut.model_validate(r) for r in rows]
        finally:
            event.remove(engine, "before_cursor_execute", listen)
    assert total == 30 and len(rows) == 30
    assert len(statements) == 2, statements  # the count and the rows: no lazy loads


def test_a_lamp_row_has_every_attribute_lamp_out_reads() -> None:
    # LampRow borrows Lamp's properties; every other field must be a column it holds.
    columns = {c.key for c in inspect(Lamp).column_attrs}
    properties = {"position", "normal", "modulation", "beacon", "survey"}
    assert all(isinstance(getattr(LampRow, p), property) for p in properties)
    for name in schemas.LampOut.model_fields:
        assert name in properties | columns | {"building_id", "level"}, name
