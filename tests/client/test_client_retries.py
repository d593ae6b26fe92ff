"""Retries: only safe calls, on 429/503/connect errors, honouring Retry-After, bounded."""

from __future__ import annotations

import email.utils
import time
from pathlib import Path

import httpx
import pytest
import yaml

from client import (
    OneLampClient,
    RateLimitedError,
    RetryPolicy,
    ServiceUnavailableError,
    TransportError,
    ValidationError,
)
from client._core import _PURE_POST_PATHS, Call, parse_nothing
from tests.support.answers import locate_answer

BUILDING = {"building_id": "lab", "name": "Lab"}
FIX = locate_answer({"x": 0.5, "y": 0.5, "z": 0.0}, "ellipse-pinhole")
LOCATE = {
    "building_id": "lab",
    "camera_id": "c",
    "observations": [{"lamp_id": "L", "center_px": [1, 2]}],
}


def test_429_with_retry_after_seconds_is_retried_after_that_long(fake, onelamp) -> None:
    fake.problem(429, "rate-limited", headers={"Retry-After": "2"}).reply(200, BUILDING)
    assert onelamp.get_building("lab").name == "Lab"
    assert len(fake.requests) == 2
    (slept,) = fake.sleeps
    # Honoured, plus at most backoff_s (0.5) of jitter so clients do not return in lockstep.
    assert 2.0 <= slept <= 2.5


def test_429_with_retry_after_http_date(fake, onelamp) -> None:
    when = email.utils.formatdate(time.time() + 5, usegmt=True)
    fake.problem(429, "rate-limited", headers={"Retry-After": when}).reply(200, BUILDING)
    onelamp.get_building("lab")
    (slept,) = fake.sleeps
    assert 3.9 <= slept <= 5.5  # the date has whole-second resolution


def test_503_without_retry_after_backs_off_exponentially_with_jitter(fake, onelamp) -> None:
    for _ in range(3):
        fake.problem(503, "service-unavailable")
    fake.reply(200, BUILDING)
    onelamp.get_building("lab")
    assert len(fake.requests) == 4
    ceilings = [0.5, 1.0, 2.0]
    assert all(c / 2 <= s <= c for s, c in zip(fake.sleeps, ceilings, strict=True))


def test_gives_up_after_max_retries_with_the_last_error(fake, onelamp) -> None:
    fake.problem(429, "rate-limited", headers={"Retry-After": "1"})
    with pytest.raises(RateLimitedError) as caught:
        onelamp.list_buildings()
    assert len(fake.requests) == 1 + 3
    assert len(fake.sleeps) == 3
    assert caught.value.retry_after == 1.0


def test_retry_after_beyond_max_backoff_is_raised_not_slept(fake, onelamp) -> None:
    fake.problem(503, "service-unavailable", headers={"Retry-After": "3600"})
    with pytest.raises(ServiceUnavailableError) as caught:
        onelamp.get_building("lab")
    assert len(fake.requests) == 1 and fake.sleeps == []
    assert caught.value.retry_after == 3600.0


def test_backoff_is_capped_by_max_backoff(fake) -> None:
    client = OneLampClient(
        "http://t", transport=httpx.MockTransport(fake), sleep=fake.sleeps.append,
        max_retries=6, backoff_s=1.0, max_backoff_s=4.0,
    )  # fmt: skip
    fake.problem(503, None)
    with client, pytest.raises(ServiceUnavailableError):
        client.get_building("lab")
    assert len(fake.sleeps) == 6 and max(fake.sleeps) <= 4.0 and fake.sleeps[-1] >= 2.0


def test_non_idempotent_post_is_not_retried(fake, onelamp) -> None:
    fake.problem(503, "service-unavailable", headers={"Retry-After": "1"}).reply(201, BUILDING)
    with pytest.raises(ServiceUnavailableError):
        onelamp.create_building("lab", "Lab")
    assert len(fake.requests) == 1 and fake.sleeps == []


def test_post_with_an_idempotency_key_is_retried_with_the_same_key(fake, onelamp) -> None:
    fake.problem(429, "rate-limited", headers={"Retry-After": "0"}).reply(201, BUILDING)
    assert onelamp.create_building("lab", "Lab", idempotency_key="op-1").building_id == "lab"
    assert [r.headers["Idempotency-Key"] for r in fake.requests] == ["op-1", "op-1"]
    assert fake.requests[0].content == fake.requests[1].content


@pytest.mark.parametrize("method", ["GET", "HEAD", "PUT", "DELETE", "OPTIONS"])
def test_idempotent_methods_are_retryable(method: str) -> None:
    assert Call(method, "/v1/anything", parse_nothing).retryable
    assert not Call("POST", "/v1/anything", parse_nothing).retryable
    assert not Call("PATCH", "/v1/anything", parse_nothing).retryable


def test_locate_and_locate_frame_are_retried(fake, onelamp) -> None:
    fake.problem(503, None).reply(200, FIX)
    onelamp.locate(LOCATE)
    fake.problem(503, None).reply(200, FIX)
    onelamp.locate_frame(b"\xff\xd8\xff", {"building_id": "lab", "camera_id": "c"})
    assert [r.url.path for r in fake.requests] == ["/v1/locate"] * 2 + ["/v1/locate/frame"] * 2
    # The buffered body is sent again identically, whole-body or multipart.
    assert fake.requests[2].content == fake.requests[3].content == b"\xff\xd8\xff"
    assert fake.requests[3].headers["X-Frame-Meta"] == fake.requests[2].headers["X-Frame-Meta"]
    fake.problem(503, None).reply(200, FIX)
    onelamp.locate_frame(b"\xff\xd8\xff", {"building_id": "lab", "camera_id": "c"}, multipart=True)
    assert fake.requests[4].content == fake.requests[5].content


def test_patch_is_not_retried(fake, onelamp) -> None:
    fake.problem(503, None)
    with pytest.raises(ServiceUnavailableError):
        onelamp.update_lamp("lab", "L", if_match="*", duty=0.4)
    assert len(fake.requests) == 1


def test_other_errors_are_not_retried(fake, onelamp) -> None:
    fake.problem(422, "validation-error")
    with pytest.raises(ValidationError):
        onelamp.locate(LOCATE)
    fake.problem(500, None)
    with pytest.raises(Exception, match="500"):
        onelamp.get_building("lab")
    assert len(fake.requests) == 2 and fake.sleeps == []


def test_connect_errors_are_retried_for_idempotent_calls(fake, onelamp) -> None:
    fake.fail(httpx.ConnectError("refused")).fail(httpx.ConnectTimeout("slow")).reply(200, BUILDING)
    assert onelamp.get_building("lab").building_id == "lab"
    assert len(fake.requests) == 3 and len(fake.sleeps) == 2


def test_connect_errors_give_up_as_transport_error(fake, onelamp) -> None:
    fake.fail(httpx.ConnectError("refused"))
    with pytest.raises(TransportError, match="refused"):
        onelamp.get_building("lab")
    assert len(fake.requests) == 4


def test_connect_errors_are_not_retried_for_plain_posts(fake, onelamp) -> None:
    fake.fail(httpx.ConnectError("refused"))
    with pytest.raises(TransportError):
        onelamp.create_key("app", ["locate"])
    assert len(fake.requests) == 1


def test_read_timeouts_are_not_retried(fake, onelamp) -> None:
    # The server may have done the work; retrying a slow server only adds to its load.
    fake.fail(httpx.ReadTimeout("slow"))
    with pytest.raises(TransportError):
        onelamp.get_building("lab")
    assert len(fake.requests) == 1


def test_max_retries_zero_disables_retries(fake) -> None:
    fake.problem(429, "rate-limited", headers={"Retry-After": "1"})
    client = OneLampClient("http://t", transport=httpx.MockTransport(fake), max_retries=0)
    with client, pytest.raises(RateLimitedError):
        client.get_building("lab")
    assert len(fake.requests) == 1


def test_policy_jitter_bounds_with_a_fixed_random_source() -> None:
    low = RetryPolicy(backoff_s=1.0, random=lambda: 0.0)
    high = RetryPolicy(backoff_s=1.0, random=lambda: 1.0)
    assert [low.backoff(a) for a in range(4)] == [0.5, 1.0, 2.0, 4.0]
    assert [high.backoff(a) for a in range(4)] == [1.0, 2.0, 4.0, 8.0]


def test_the_posts_retried_without_a_key_are_the_ones_the_contract_marks_safe() -> None:
    """The server declares its pure POSTs once (server/api/policy.py) and the document marks
    them ``x-onelamp-retry-safe``; the client retries exactly those without a key."""
    spec = yaml.safe_load((Path(__file__).resolve().parents[2] / "openapi.yaml").read_text())
    marked = {
        path
        for path, ops in spec["paths"].items()
        if ops.get("post", {}).get("x-onelamp-retry-safe")
    }
    assert marked and marked == _PURE_POST_PATHS
