"""The body-read watchdog: one timer for every upload, slow ones get a 408, others don't notice.

The slow client is made slow by the test itself (its ``receive`` never delivers), so nothing
here depends on how fast the machine is; the timeout is short, and generous bounds are only on
how the run ends, never on how long it takes.
"""

from __future__ import annotations

import asyncio

from app.api.limits import BodyReadWatchdog, read_body


def _receiver(body: bytes, stall: asyncio.Event | None = None):
    async def receive() -> dict:
        if stall is not None:
            await stall.wait()  # never set: this client never sends
        return {"type": "http.request", "body": body, "more_body": False}

    return receive


def test_a_stalled_upload_gets_408_and_fast_ones_beside_it_do_not() -> None:
    async def run():
        watchdog = BodyReadWatchdog(timeout_s=0.2)
        stall = asyncio.Event()
        slow = asyncio.create_task(read_body(_receiver(b"", stall), None, 1000, 0.2, watchdog))
        fast = [
            await read_body(_receiver(b'{"a": %d}' % i), None, 1000, 0.2, watchdog)
            for i in range(50)
        ]
        problem, body = await asyncio.wait_for(slow, timeout=30)
        return problem, body, fast, watchdog

    problem, body, fast, watchdog = asyncio.run(run())
    assert problem is not None and problem["status"] == 408 and body == b""
    assert "0.2 s" in problem["detail"]
    assert all(p is None for p, _ in fast)
    assert [b for _, b in fast] == [b'{"a": %d}' % i for i in range(50)]
    assert not watchdog._reading and not watchdog._expired  # nothing left behind


def test_the_task_goes_on_after_a_408() -> None:
    # The cancellation that ended the read is consumed: the request's task can still await
    # (to send the 408) without being cancelled again.
    async def run():
        watchdog = BodyReadWatchdog(timeout_s=0.05)
        problem, _ = await read_body(
            _receiver(b"", asyncio.Event()), None, 1000, 0.05, watchdog
        )
        await asyncio.sleep(0.01)
        return problem

    assert asyncio.run(run())["status"] == 408


def test_an_outside_cancel_is_not_turned_into_a_408() -> None:
    async def run():
        watchdog = BodyReadWatchdog(timeout_s=60)
        task = asyncio.create_task(
            read_body(_receiver(b"", asyncio.Event()), None, 1000, 60, watchdog)
        )
        await asyncio.sleep(0.01)
        task.cancel()
        try:
            await task
        except asyncio.CancelledError:
            return "cancelled", watchdog
        return "answered", watchdog

    outcome, watchdog = asyncio.run(run())
    assert outcome == "cancelled"
    assert not watchdog._reading


def test_a_body_already_there_is_read_without_the_watchdog() -> None:
    # The common case: the body came with the head, receive() answers without waiting, so
    # no read is registered and no watchdog task is started.
    async def run():
        watchdog = BodyReadWatchdog(timeout_s=60)
        got = await read_body(_receiver(b'{"a": 1}'), None, 1000, 60, watchdog)
        return got, watchdog

    (problem, body), watchdog = asyncio.run(run())
    assert problem is None and body == b'{"a": 1}'
    assert watchdog._watcher is None and not watchdog._reading


def test_a_body_that_makes_the_reader_wait_is_read_whole_under_the_watchdog() -> None:
    # The first receive() waits (the body is still on its way), then the body comes in two
    # parts: the read resumes where it waited and joins them; the watchdog saw it.
    async def run():
        watchdog = BodyReadWatchdog(timeout_s=60)
        arrived = asyncio.Event()
        parts = [
            {"type": "http.request", "body": b'{"a": ', "more_body": True},
            {"type": "http.request", "body": b"2}", "more_body": False},
        ]

        async def receive() -> dict:
            await arrived.wait()
            return parts.pop(0)

        reader = asyncio.create_task(read_body(receive, None, 1000, 60, watchdog))
        await asyncio.sleep(0)
        watched = reader in watchdog._reading
        arrived.set()
        got = await asyncio.wait_for(reader, timeout=30)
        return got, watched, watchdog

    (problem, body), watched, watchdog = asyncio.run(run())
    assert problem is None and body == b'{"a": 2}'
    assert watched and not watchdog._reading


def test_a_client_gone_before_its_body_is_reported() -> None:
    from app.api.limits import ClientGone

    async def gone() -> dict:
        return {"type": "http.disconnect"}

    async def run():
        await read_body(gone, None, 1000, 60, BodyReadWatchdog(timeout_s=60))

    try:
        asyncio.run(run())
    except ClientGone:
        return
    raise AssertionError("a disconnect before the body must raise ClientGone")
