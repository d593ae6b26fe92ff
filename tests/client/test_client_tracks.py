"""The tracks methods beyond the request table: the multipart epoch with frames, a failed
epoch never retried, and the async client parsing the same typed answers."""

from __future__ import annotations

import asyncio
import email
import email.policy
import json

import pytest

from client import AsyncOneLampClient, OneLampClient, ServiceUnavailableError, TrackEpochResult
from client.models import TrackEpoch, TrackFrame
from tests.client.test_client_requests import EPOCH_RESULT, TRACK, TRACK_DETAIL, TRACK_ID

JPEG = b"\xff\xd8\xff\xe0" + b"\x00" * 16
ORIENTATION = {"euler_deg": {"yaw": 10.0, "pitch": 0.0, "roll": 0.0}}


def test_post_track_frames_sends_the_epoch_and_one_frame_part_each(fake, onelamp, tmp_path):
    fake.reply(200, EPOCH_RESULT)
    second = tmp_path / "second.jpg"
    second.write_bytes(JPEG)
    frames = [
        (TrackFrame.model_validate({"t": 0.1, "orientation": ORIENTATION}), JPEG),
        ({"t": 0.3, "orientation": ORIENTATION, "lamp_hint": "L-1"}, second),
    ]
    epoch = TrackEpoch.model_validate({"sequence": 1, "steps": [{"t": 0.2}]})
    result = onelamp.post_track_frames(TRACK_ID, epoch, frames)

    request = fake.last
    assert (request.method, request.url.path) == ("POST", f"/v1/tracks/{TRACK_ID}/epochs:frames")
    head = f"Content-Type: {request.headers['Content-Type']}\r\n\r\n".encode()
    message = email.message_from_bytes(head + request.content, policy=email.policy.HTTP)
    parts = list(message.iter_parts())  # type: ignore[attr-defined]
    assert [p.get_param("name", header="content-disposition") for p in parts] == [
        "epoch", "frame", "frame"
    ]  # fmt: skip
    assert json.loads(parts[0].get_content()) == {
        "sequence": 1,
        "steps": [{"t": 0.2}],
        "frames": [
            {"t": 0.1, "orientation": ORIENTATION},
            {"t": 0.3, "orientation": ORIENTATION, "lamp_hint": "L-1"},
        ],
    }
    assert [p.get_content_type() for p in parts[1:]] == ["image/jpeg", "image/jpeg"]
    assert parts[2].get_filename() == "second.jpg"
    assert isinstance(result, TrackEpochResult)
    assert result.state is not None and result.state.level is not None
    assert result.measurements[0].kind == "step"


def test_an_epoch_is_never_retried(fake, onelamp: OneLampClient) -> None:
    """A retry after a lost answer would be a stale sequence: the 503 is the caller's."""
    fake.problem(503, "overloaded", headers={"Retry-After": "0"})
    with pytest.raises(ServiceUnavailableError):
        onelamp.post_track_epoch(TRACK_ID, {"sequence": 1})
    with pytest.raises(ServiceUnavailableError):
        onelamp.post_track_frames(
            TRACK_ID, {"sequence": 1}, [({"t": 0, "orientation": ORIENTATION}, JPEG)]
        )
    assert len(fake.requests) == 2


def test_async_tracks_methods_parse_the_same_models(
    fake, async_onelamp: AsyncOneLampClient
) -> None:
    async def scenario() -> None:
        async with async_onelamp as onelamp:
            fake.reply(201, TRACK)
            track = await onelamp.create_track("lab", "cam-1")
            assert track.track_id == TRACK_ID and track.state is None
            fake.reply(200, EPOCH_RESULT)
            epoch = await onelamp.post_track_epoch(track.track_id, {"sequence": 1})
            assert epoch.state is not None and epoch.state.accuracy.horizontal_m == 0.4
            fake.reply(200, TRACK_DETAIL)
            detail = await onelamp.get_track(track.track_id)
            assert detail.smoothed[0].position.frame == "building:lab"
            fake.reply(200, {"device_id": "phone-1", "deleted": 2, "tracks_deleted": 1})
            assert (await onelamp.erase_device("phone-1")).tracks_deleted == 1

    asyncio.run(scenario())
