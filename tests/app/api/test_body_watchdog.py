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
