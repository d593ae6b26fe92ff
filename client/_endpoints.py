"""The API surface, written once for the sync and the async client.

Each method builds a :class:`~client._core.Call` and hands it to ``self._run``, which the
sync client implements by sending and returning the result, and the async client by returning
an awaitable of it. Return annotations describe the synchronous client.

Conventions:

* ``if_match`` is required on every replace, update and delete (the server answers 428
  without it): pass the ``etag`` of the object you read, or ``"*"`` to overwrite whatever
  is stored.
* ``idempotency_key`` on a create makes it safe to retry (sent as ``Idempotency-Key``); without
  one, a create is never retried, since a lost answer would otherwise duplicate the write.
* Bodies may be the client's models or plain mappings; mappings are sent as given.
* ``list_*`` return one :class:`~client.models.Page`; ``iter_*`` walk all pages.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import httpx

from client._core import (
    Call,
    ModelT,
    ResourceT,
    as_body,
    field_of,
    frame_call,
    image_part,
    multipart_call,
    parse_json,
    parse_model,
    parse_nothing,
    parse_page,
    parse_resource,
    path,
)
from client.models import (
    LENIENT,
    ApiKey,
    Building,
    Calibration,
    CalibrationReference,
    Camera,
    CreatedKey,
    DeviceErased,
    FrameMeta,
    Georeference,
    GeoreferenceResult,
    GeoreferenceTestResult,
    ImportReport,
    IntrinsicsCalibration,
    Lamp,
    Level,
    LocateRequest,
    LocateResponse,
    Page,
    Reference,
    RowTimeCalibration,
    RssFitReport,
    SurveyCheck,
    TaggedResponse,
    Track,
    TrackDetail,
    TrackEpoch,
    TrackEpochResult,
    TrackFrame,
)

Body = Mapping[str, Any]
PageCall = Callable[[int], Call[Page[Any]]]

DEFAULT_PAGE_SIZE = 100


def _list_call(
    path_: str, model: type[ModelT], limit: int | None, offset: int | None, **filters: Any
) -> Call[Page[ModelT]]:
    return Call(
        "GET", path_, parse_page(model), params={**filters, "limit": limit, "offset": offset}
    )


def _pager(path_: str, model: type[ModelT], page_size: int, **filters: Any) -> PageCall:
    return lambda offset: _list_call(path_, model, page_size, offset, **filters)


def _create(
    path_: str, body: Any, model: type[ResourceT], idempotency_key: str | None
) -> Call[ResourceT]:
    return Call(
        "POST", path_, parse_resource(model), json=as_body(body), idempotency_key=idempotency_key
    )


def _write(
    method: Literal["PUT", "PATCH"], path_: str, body: Any, model: type[ResourceT], if_match: str
) -> Call[ResourceT]:
    return Call(
        method, path_, parse_resource(model), json=as_body(body), headers={"If-Match": if_match}
    )


def _delete(path_: str, if_match: str | None = None) -> Call[None]:
    headers = {"If-Match": if_match} if if_match is not None else {}
    return Call("DELETE", path_, parse_nothing, headers=headers)


def _lamp_import_body(lamps: Sequence[Lamp | Body] | str | Path) -> dict[str, Any]:
    """Keyword arguments of the import call for a list, CSV text, or a .json / .csv file."""
    if isinstance(lamps, Path):
        suffix = lamps.suffix.lower()
        if suffix == ".csv":
            lamps = lamps.read_text(encoding="utf-8")
        elif suffix == ".json":
            loaded = json.loads(lamps.read_text(encoding="utf-8"))
            # A data set's scenario.json holds its lamps under "lamps".
            lamps = loaded["lamps"] if isinstance(loaded, dict) and "lamps" in loaded else loaded
        else:
            raise ValueError(f"{lamps}: expected a .json or .csv file")
    if isinstance(lamps, str):
        return {"content": lamps.encode("utf-8"), "headers": {"Content-Type": "text/csv"}}
    if not isinstance(lamps, Sequence):
        raise TypeError("lamps must be a list of lamp bodies, CSV text, or a Path")
    return {"json": [as_body(lamp) for lamp in lamps]}


TaggedT = TypeVar("TaggedT", bound=TaggedResponse)


def _parse_tagged(model: type[TaggedT]) -> Callable[[httpx.Response], TaggedT]:
    """Parse a write's answer and keep the written resource's new ``ETag``."""

    def parse(response: httpx.Response) -> TaggedT:
        out = model.model_validate(response.json(), context=LENIENT)
        out.etag = response.headers.get("ETag")
        return out

    return parse


def _parse_text(response: httpx.Response) -> str:
    return response.text


class Endpoints:
    """Every OneLamp v1 operation; subclasses provide ``_run`` and ``_iterate``."""

    def _run(self, call: Call[Any]) -> Any:
        raise NotImplementedError

    def _iterate(self, page_call: PageCall) -> Any:
        raise NotImplementedError

    # --- buildings ----------------------------------------------------------------------------

    def create_building(
        self,
        building_id: str,
        name: str,
        *,
        georeference: Georeference | Body | None = None,
        idempotency_key: str | None = None,
    ) -> Building:
        """Create a building (``POST /v1/buildings``)."""
        body: dict[str, Any] = {"building_id": building_id, "name": name}
        if georeference is not None:
            body["georeference"] = georeference
        return self._run(_create("/v1/buildings", body, Building, idempotency_key))

    def get_building(self, building_id: str) -> Building:
        """Read a building, with its ``etag``."""
        return self._run(Call("GET", path("buildings", building_id), parse_resource(Building)))

    def list_buildings(
        self, *, limit: int | None = None, offset: int | None = None
    ) -> Page[Building]:
        """One page of buildings."""
        return self._run(_list_call("/v1/buildings", Building, limit, offset))

    def iter_buildings(self, *, page_size: int = DEFAULT_PAGE_SIZE) -> Iterator[Building]:
        """All buildings, page by page."""
        return self._iterate(_pager("/v1/buildings", Building, page_size))

    def update_building(self, building_id: str, *, if_match: str, **fields: Any) -> Building:
        """Change some fields (``PATCH``: ``name``, ``georeference``; None clears a field)."""
        return self._run(
            _write("PATCH", path("buildings", building_id), fields, Building, if_match)
        )

    def delete_building(self, building_id: str, *, if_match: str) -> None:
        """Delete a building."""
        return self._run(_delete(path("buildings", building_id), if_match))

    # --- levels -------------------------------------------------------------------------------

    def create_level(
        self,
        building_id: str,
        ordinal: int,
        short_name: str,
        elevation_m: float = 0.0,
        *,
        idempotency_key: str | None = None,
    ) -> Level:
        """Add a level to a building."""
        body = {"ordinal": ordinal, "short_name": short_name, "elevation_m": elevation_m}
        return self._run(
            _create(path("buildings", building_id, "levels"), body, Level, idempotency_key)
        )

    def get_level(self, building_id: str, ordinal: int) -> Level:
        """Read a level, with its ``etag``."""
        return self._run(
            Call("GET", path("buildings", building_id, "levels", ordinal), parse_resource(Level))
        )

    def list_levels(
        self, building_id: str, *, limit: int | None = None, offset: int | None = None
    ) -> Page[Level]:
        """One page of a building's levels."""
        return self._run(_list_call(path("buildings", building_id, "levels"), Level, limit, offset))

    def iter_levels(
        self, building_id: str, *, page_size: int = DEFAULT_PAGE_SIZE
    ) -> Iterator[Level]:
        """All levels of a building."""
        return self._iterate(_pager(path("buildings", building_id, "levels"), Level, page_size))

    def update_level(
        self, building_id: str, ordinal: int, *, if_match: str, **fields: Any
    ) -> Level:
        """Change some fields of a level (``short_name``, ``elevation_m``)."""
        where = path("buildings", building_id, "levels", ordinal)
        return self._run(_write("PATCH", where, fields, Level, if_match))

    def delete_level(self, building_id: str, ordinal: int, *, if_match: str) -> None:
        """Delete a level."""
        return self._run(_delete(path("buildings", building_id, "levels", ordinal), if_match))

    # --- lamps --------------------------------------------------------------------------------

    def create_lamp(
        self, building_id: str, lamp: Lamp | Body, *, idempotency_key: str | None = None
    ) -> Lamp:
        """Add a surveyed lamp (bumps the building's ``lamp_db_version``)."""
        return self._run(
            _create(path("buildings", building_id, "lamps"), lamp, Lamp, idempotency_key)
        )

    def get_lamp(self, building_id: str, lamp_id: str) -> Lamp:
        """Read a lamp, with its ``etag``."""
        return self._run(
            Call("GET", path("buildings", building_id, "lamps", lamp_id), parse_resource(Lamp))
        )

    def list_lamps(
        self, building_id: str, *, limit: int | None = None, offset: int | None = None
    ) -> Page[Lamp]:
        """One page of a building's lamps."""
        return self._run(_list_call(path("buildings", building_id, "lamps"), Lamp, limit, offset))

    def iter_lamps(self, building_id: str, *, page_size: int = DEFAULT_PAGE_SIZE) -> Iterator[Lamp]:
        """All lamps of a building."""
        return self._iterate(_pager(path("buildings", building_id, "lamps"), Lamp, page_size))

    def replace_lamp(
        self, building_id: str, lamp_id: str, lamp: Lamp | Body, *, if_match: str
    ) -> Lamp:
        """Replace a lamp record as a whole (``PUT``)."""
        where = path("buildings", building_id, "lamps", lamp_id)
        return self._run(_write("PUT", where, lamp, Lamp, if_match))

    def update_lamp(self, building_id: str, lamp_id: str, *, if_match: str, **fields: Any) -> Lamp:
        """Change some fields of a lamp (``PATCH``; None clears an optional field)."""
        where = path("buildings", building_id, "lamps", lamp_id)
        return self._run(_write("PATCH", where, fields, Lamp, if_match))

    def delete_lamp(self, building_id: str, lamp_id: str, *, if_match: str) -> None:
        """Delete a lamp."""
        return self._run(_delete(path("buildings", building_id, "lamps", lamp_id), if_match))

    def import_lamps(
        self,
        building_id: str,
        lamps: Sequence[Lamp | Body] | str | Path,
        *,
        mode: Literal["create", "upsert"] = "create",
        idempotency_key: str | None = None,
    ) -> ImportReport:
        """Bulk-import lamps, all or nothing.

        Parameters
        ----------
        lamps
            A list of lamp bodies (sent as JSON), CSV text with a header row (sent as
            ``text/csv``), or a :class:`~pathlib.Path` to a ``.json`` file (a list, or an object
            with ``"lamps"`` such as a data set's ``scenario.json``) or a ``.csv`` file.
        mode
            ``"create"`` makes an existing ``lamp_id`` a row error; ``"upsert"`` replaces it.

        Raises
        ------
        ImportRejectedError
            Some rows were bad; nothing was written; ``.rows`` tells which and why.
        """
        call = Call(
            "POST",
            path("buildings", building_id, "lamps") + ":import",
            parse_model(ImportReport),
            params={"mode": mode},
            idempotency_key=idempotency_key,
            **_lamp_import_body(lamps),
        )
        return self._run(call)

    # --- cameras ------------------------------------------------------------------------------

    def create_camera(self, camera: Camera | Body, *, idempotency_key: str | None = None) -> Camera:
        """Register a camera profile."""
        return self._run(_create("/v1/cameras", camera, Camera, idempotency_key))

    def get_camera(self, camera_id: str) -> Camera:
        """Read a camera profile, with its ``etag``."""
        return self._run(Call("GET", path("cameras", camera_id), parse_resource(Camera)))

    def list_cameras(self, *, limit: int | None = None, offset: int | None = None) -> Page[Camera]:
        """One page of camera profiles."""
        return self._run(_list_call("/v1/cameras", Camera, limit, offset))

    def iter_cameras(self, *, page_size: int = DEFAULT_PAGE_SIZE) -> Iterator[Camera]:
        """All camera profiles."""
        return self._iterate(_pager("/v1/cameras", Camera, page_size))

    def replace_camera(self, camera: Camera | Body, *, if_match: str) -> Camera:
        """Replace the profile named by ``camera``'s ``camera_id`` (``PUT``)."""
        where = path("cameras", field_of(camera, "camera_id"))
        return self._run(_write("PUT", where, camera, Camera, if_match))

    def delete_camera(self, camera_id: str, *, if_match: str) -> None:
        """Delete a camera profile."""
        return self._run(_delete(path("cameras", camera_id), if_match))

    # --- references and calibrations ----------------------------------------------------------

    def add_reference(
        self,
        building_id: str,
        lamp_id: str,
        reference: Reference | Body,
        *,
        image: bytes | Path | None = None,
        content_type: str | None = None,
        idempotency_key: str | None = None,
    ) -> Reference:
        """Store a reference observation of a lamp (Chen calibration input).

        With ``image``, the frame is uploaded as multipart (``image`` + ``meta`` = ``reference``)
        and the server extracts the features; without, ``reference`` carries them as JSON.
        """
        where = path("buildings", building_id, "lamps", lamp_id, "references")
        if image is None:
            return self._run(_create(where, reference, Reference, idempotency_key))
        call = multipart_call(
            where,
            parse_resource(Reference),
            image,
            reference,
            content_type=content_type,
            filename=None,
            idempotency_key=idempotency_key,
        )
        return self._run(call)

    def list_references(
        self, building_id: str, lamp_id: str, *, limit: int | None = None, offset: int | None = None
    ) -> Page[Reference]:
        """One page of a lamp's reference observations."""
        where = path("buildings", building_id, "lamps", lamp_id, "references")
        return self._run(_list_call(where, Reference, limit, offset))

    def iter_references(
        self, building_id: str, lamp_id: str, *, page_size: int = DEFAULT_PAGE_SIZE
    ) -> Iterator[Reference]:
        """All reference observations of a lamp."""
        where = path("buildings", building_id, "lamps", lamp_id, "references")
        return self._iterate(_pager(where, Reference, page_size))

    def create_calibration(
        self,
        building_id: str,
        lamp_id: str,
        camera_id: str,
        references: Sequence[CalibrationReference | Body],
        *,
        idempotency_key: str | None = None,
    ) -> Calibration:
        """Run Chen's calibration from three references, in the paper's order.

        References 1 and 2 are at known receiver positions; 3 is taken at 2's position turned
        90° about the optical axis. Each is features (``receiver_position``, ``center_px``,
        ``beacon_px``) or ``{"reference_id": …}`` naming a stored reference.
        """
        body = {
            "building_id": building_id,
            "lamp_id": lamp_id,
            "camera_id": camera_id,
            "references": list(references),
        }
        call = Call(
            "POST",
            "/v1/calibrations",
            parse_model(Calibration),
            json=as_body(body),
            idempotency_key=idempotency_key,
        )
        return self._run(call)

    def list_calibrations(
        self,
        *,
        building_id: str | None = None,
        lamp_id: str | None = None,
        camera_id: str | None = None,
        limit: int | None = None,
        offset: int | None = None,
    ) -> Page[Calibration]:
        """One page of calibrations, optionally filtered."""
        filters = {"building_id": building_id, "lamp_id": lamp_id, "camera_id": camera_id}
        return self._run(_list_call("/v1/calibrations", Calibration, limit, offset, **filters))

    def iter_calibrations(
        self,
        *,
        building_id: str | None = None,
        lamp_id: str | None = None,
        camera_id: str | None = None,
        page_size: int = DEFAULT_PAGE_SIZE,
    ) -> Iterator[Calibration]:
        """All calibrations matching the filters."""
        filters = {"building_id": building_id, "lamp_id": lamp_id, "camera_id": camera_id}
        return self._iterate(_pager("/v1/calibrations", Calibration, page_size, **filters))

    # --- keys ---------------------------------------------------------------------------------

    def create_key(
        self,
        name: str,
        scopes: Sequence[str],
        *,
        buildings: Sequence[str] | None = None,
        idempotency_key: str | None = None,
    ) -> CreatedKey:
        """Issue an API key (scope ``admin``); the returned ``secret`` is shown only this once.

        ``buildings`` limits the key to those building ids (default: every building).
        """
        body: dict[str, object] = {"name": name, "scopes": list(scopes)}
        if buildings is not None:
            body["buildings"] = list(buildings)
        call = Call(
            "POST", "/v1/keys", parse_model(CreatedKey), json=body, idempotency_key=idempotency_key
        )
        return self._run(call)

    def list_keys(self, *, limit: int | None = None, offset: int | None = None) -> Page[ApiKey]:
        """One page of API keys (no secrets; revoked keys carry ``revoked_at``)."""
        return self._run(_list_call("/v1/keys", ApiKey, limit, offset))

    def iter_keys(self, *, page_size: int = DEFAULT_PAGE_SIZE) -> Iterator[ApiKey]:
        """All API keys."""
        return self._iterate(_pager("/v1/keys", ApiKey, page_size))

    def revoke_key(self, key_id: str) -> None:
        """Revoke an API key (``DELETE /v1/keys/{key_id}``)."""
        return self._run(_delete(path("keys", key_id)))

    # --- locate -------------------------------------------------------------------------------

    def locate(self, request: LocateRequest | Body) -> LocateResponse:
        """Position from features the phone extracted (``POST /v1/locate``; retried safely)."""
        return self._run(
            Call("POST", "/v1/locate", parse_model(LocateResponse), json=as_body(request))
        )

    def locate_frame(
        self,
        image: bytes | Path,
        meta: FrameMeta | Body,
        *,
        content_type: str | None = None,
        filename: str | None = None,
        multipart: bool = False,
    ) -> LocateResponse:
        """Position from a camera frame (``POST /v1/locate/frame``; docs/api.md#frame-uploads).

        Parameters
        ----------
        image
            JPEG, PNG or WebP bytes, or a path to such a file.
        meta
            The locate body without ``observations`` (plus optional ``rss``, ``lamp_hint``,
            ``rolling_axis``); sent as JSON in the ``X-Frame-Meta`` header, or as the
            ``meta`` part of a multipart upload.
        content_type
            The image's media type; by default sniffed from its bytes, then its file name.
        multipart
            Send a multipart ``image`` + ``meta`` body. By default the image is the whole body
            (cheaper for the server: no envelope to parse); an image whose type is not JPEG,
            PNG or WebP goes multipart whatever this says, and the server judges its bytes.
        """
        call = frame_call(
            "/v1/locate/frame",
            parse_model(LocateResponse),
            image,
            meta,
            content_type=content_type,
            filename=filename,
            multipart=multipart,
        )
        return self._run(call)

    # --- survey workflows ---------------------------------------------------------------------

    def check_survey(
        self,
        building_id: str,
        *,
        receiver_height_m: float | None = None,
        footprint_margin_m: float | None = None,
    ) -> SurveyCheck:
        """What in a building's lamp survey would hurt positioning (``GET …/survey:check``):
        confusable signals, unreadable ITF packets, missing parameters, misplaced lamps."""
        params = {"receiver_height_m": receiver_height_m, "footprint_margin_m": footprint_margin_m}
        where = path("buildings", building_id) + "/survey:check"
        return self._run(Call("GET", where, parse_model(SurveyCheck), params=params))

    def export_lamps(
        self,
        building_id: str,
        *,
        format: Literal["json", "csv", "geojson"] = "json",
        crs: Literal["local", "wgs84"] = "local",
    ) -> str:
        """The building's lamps as JSON, CSV or GeoJSON text, importable as it is.

        ``crs="wgs84"`` (GeoJSON only) gives ``[lon, lat, alt]`` through the building's
        georeference; ``"local"`` the building's frame.
        """
        where = path("buildings", building_id, "lamps") + ":export"
        params = {"format": format, "crs": crs}
        return self._run(Call("GET", where, _parse_text, params=params))

    def set_georeference(
        self, building_id: str, georeference: Body, *, if_match: str
    ) -> GeoreferenceResult:
        """Set where the building sits on the Earth (``PUT …/georeference``).

        Either ``{"origin_lat", "origin_lon", "origin_alt_m", "rotation_deg"}`` (rotation: the
        compass bearing of the building's +y axis, clockwise from true north) or
        ``{"control_points": [{"local": {x, y, z}, "wgs84": {lat, lon, alt}}, …]}`` (three or
        more; fitted by least squares, residuals in the answer). ``if_match``: the building's
        ETag. The answer's ``etag`` is the building's new one.
        """
        call = Call(
            "PUT",
            path("buildings", building_id, "georeference"),
            _parse_tagged(GeoreferenceResult),
            json=as_body(georeference),
            headers={"If-Match": if_match},
        )
        return self._run(call)

    def try_georeference(
        self,
        building_id: str,
        *,
        local: Sequence[Body] = (),
        wgs84: Sequence[Body] = (),
        georeference: Body | None = None,
    ) -> GeoreferenceTestResult:
        """Convert ``local`` points to WGS84 and ``wgs84`` points to local, both and back
        (``POST …/georeference:test``), with the stored georeference or a candidate one."""
        body: dict[str, Any] = {"local": list(local), "wgs84": list(wgs84)}
        if georeference is not None:
            body["georeference"] = georeference
        call = Call(
            "POST",
            path("buildings", building_id) + "/georeference:test",
            parse_model(GeoreferenceTestResult),
            json=as_body(body),
        )
        return self._run(call)

    def fit_rss_model(
        self,
        building_id: str,
        lamp_id: str,
        rows: Sequence[Body],
        *,
        form: Literal["optical", "electrical"] = "optical",
        validation_rows: Sequence[Body] = (),
        fixed: Body | None = None,
        loss: str | None = None,
        loss_scale: float | None = None,
        apply: bool = True,
        include_rows: bool = True,
        if_match: str | None = None,
    ) -> RssFitReport:
        """Fit the lamp's RSS model to survey rows and (``apply``) store it on the lamp.

        Each row is ``{"position": {x, y, z}, "rss": …}`` with an optional ``"normal"``
        (photodiode normal, default straight up) or ``"tilt": {"angle_deg", "azimuth_deg"}``.
        ``validation_rows`` are held out: only evaluated. ``if_match`` (the lamp's ETag) is
        required when ``apply`` is true; ``apply=False`` is a dry run.
        """
        body: dict[str, Any] = {
            "form": form,
            "rows": list(rows),
            "validation_rows": list(validation_rows),
            "apply": apply,
            "include_rows": include_rows,
        }
        for name, value in (("fixed", fixed), ("loss", loss), ("loss_scale", loss_scale)):
            if value is not None:
                body[name] = value
        call = Call(
            "POST",
            path("buildings", building_id, "lamps", lamp_id) + "/rss-model:fit",
            _parse_tagged(RssFitReport),
            json=as_body(body),
            headers={"If-Match": if_match} if if_match is not None else {},
        )
        return self._run(call)

    def calibrate_camera(
        self,
        camera_id: str,
        images: Sequence[bytes | Path],
        meta: Body,
        *,
        if_match: str | None = None,
    ) -> IntrinsicsCalibration:
        """Calibrate a camera's intrinsics and distortion from views of a calibration board
        (``POST /v1/cameras/{id}/intrinsics:calibrate``, multipart).

        ``meta``: ``{"columns", "rows", "square_size_m"}`` (a chessboard's inner corners), or a
        ChArUco board (``"pattern": "charuco"``, squares, ``marker_size_m``, ``dictionary``);
        optional requirements and ``"apply": false`` for a dry run. ``if_match`` (the camera's
        ETag) is required unless it is a dry run.
        """
        files = [("image", image_part(image, None, None)) for image in images]
        call = Call(
            "POST",
            path("cameras", camera_id) + "/intrinsics:calibrate",
            _parse_tagged(IntrinsicsCalibration),
            data={"meta": json.dumps(as_body(meta), allow_nan=False)},
            files=files,
            headers={"If-Match": if_match} if if_match is not None else {},
        )
        return self._run(call)

    def calibrate_row_time(
        self,
        camera_id: str,
        images: Sequence[bytes | Path],
        *,
        building_id: str | None = None,
        frequencies_hz: Sequence[float] | None = None,
        initial_row_time_s: float | None = None,
        max_error: float | None = None,
        outlier_tolerance: float | None = None,
        apply: bool = True,
        if_match: str | None = None,
    ) -> RowTimeCalibration:
        """Measure a camera's rolling-shutter row time from frames of PWM lamps
        (``POST /v1/cameras/{id}/row-time:calibrate``, multipart) and, unless ``apply`` is
        false, store it on the profile.

        The known frequencies come from ``building_id`` (its PWM lamps) or ``frequencies_hz``
        (give one). The frames are decoded at ``initial_row_time_s`` (default: the profile's
        row time); ``max_error`` bounds how far off that may be. ``if_match`` (the camera's
        ETag) is required unless it is a dry run.
        """
        meta: dict[str, Any] = {"apply": apply}
        if building_id is not None:
            meta["building_id"] = building_id
        if frequencies_hz is not None:
            meta["frequencies_hz"] = list(frequencies_hz)
        for name, value in (
            ("initial_row_time_s", initial_row_time_s),
            ("max_error", max_error),
            ("outlier_tolerance", outlier_tolerance),
        ):
            if value is not None:
                meta[name] = value
        files = [("image", image_part(image, None, None)) for image in images]
        call = Call(
            "POST",
            path("cameras", camera_id) + "/row-time:calibrate",
            _parse_tagged(RowTimeCalibration),
            data={"meta": json.dumps(meta, allow_nan=False)},
            files=files,
            headers={"If-Match": if_match} if if_match is not None else {},
        )
        return self._run(call)

    # --- tracks -------------------------------------------------------------------------------

    def create_track(
        self,
        building_id: str,
        camera_id: str,
        *,
        device_id: str | None = None,
        idempotency_key: str | None = None,
    ) -> Track:
        """Open a track (``POST /v1/tracks``); the answer's ``track_id`` names it.

        ``device_id`` (the app installation's pseudonymous id, as ``X-Device-ID`` of the locate
        routes) makes the track erasable with :meth:`erase_device`.
        """
        body: dict[str, Any] = {"building_id": building_id, "camera_id": camera_id}
        if device_id is not None:
            body["device_id"] = device_id
        call = Call(
            "POST", "/v1/tracks", parse_model(Track), json=body, idempotency_key=idempotency_key
        )
        return self._run(call)

    def post_track_epoch(self, track_id: str, epoch: TrackEpoch | Body) -> TrackEpochResult:
        """Apply one epoch (``POST /v1/tracks/{id}/epochs``): its ``sequence`` must be the
        track's last plus one. Never retried: a lost answer's retry would be a stale sequence
        (409); read the track to see whether it was applied."""
        call = Call(
            "POST",
            path("tracks", track_id, "epochs"),
            parse_model(TrackEpochResult),
            json=as_body(epoch),
        )
        return self._run(call)

    def post_track_frames(
        self,
        track_id: str,
        epoch: TrackEpoch | Body,
        frames: Sequence[tuple[TrackFrame | Body, bytes | Path]],
    ) -> TrackEpochResult:
        """Apply an epoch with camera frames (``POST /v1/tracks/{id}/epochs:frames``,
        multipart): each ``(frame, image)`` runs the frame path of ``/v1/locate/frame`` at the
        frame's time and orientation, and the lamps it identifies enter the filter. Never
        retried, as :meth:`post_track_epoch`."""
        body = {**as_body(epoch), "frames": [as_body(frame) for frame, _ in frames]}
        files = [("frame", image_part(image, None, None)) for _, image in frames]
        call = Call(
            "POST",
            path("tracks", track_id) + "/epochs:frames",
            parse_model(TrackEpochResult),
            data={"epoch": json.dumps(body, allow_nan=False)},
            files=files,
        )
        return self._run(call)

    def get_track(self, track_id: str) -> TrackDetail:
        """The track's state and its trajectory, filtered and smoothed."""
        return self._run(Call("GET", path("tracks", track_id), parse_model(TrackDetail)))

    def delete_track(self, track_id: str) -> None:
        """Delete a track and everything stored of it."""
        return self._run(_delete(path("tracks", track_id)))

    def erase_device(self, device_id: str) -> DeviceErased:
        """Erase a device's history (``DELETE /v1/devices/{id}/fixes``): its fix log rows and
        the tracks opened with its ``device_id``, in every building the key reaches."""
        call = Call("DELETE", path("devices", device_id, "fixes"), parse_model(DeviceErased))
        return self._run(call)

    # --- escape hatch -------------------------------------------------------------------------

    def request_json(
        self,
        method: str,
        path_: str,
        *,
        json: Any = None,
        params: Mapping[str, Any] | None = None,
        headers: Mapping[str, str] | None = None,
        idempotency_key: str | None = None,
    ) -> Any:
        """Any endpoint this client has no method for; same auth, retries and error mapping.

        Returns the decoded JSON body (None when empty).
        """
        call = Call(
            method.upper(),
            path_,
            parse_json,
            params=params,
            json=as_body(json),
            headers=dict(headers or {}),
            idempotency_key=idempotency_key,
        )
        return self._run(call)
