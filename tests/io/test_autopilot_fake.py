"""The in-memory fake link behaves like the real ones (same state machine, same refusals)."""

from __future__ import annotations

import asyncio

from swarm_ca.io.autopilot import (
    AutopilotLink,
    AvoidanceChanged,
    AvoidanceState,
    FakeAutopilotLink,
    Firmware,
    PlaneGuidedTargets,
    VelocityNed,
)

S = AvoidanceState


def test_fake_enter_stream_yield_and_end() -> None:
    asyncio.run(_fake())


async def _fake() -> None:
    fake = FakeAutopilotLink(vehicle_id=4, firmware=Firmware.ARDUCOPTER)
    link: AutopilotLink = fake
    seen: list[object] = []
    link.subscribe(seen.append)
    link.set_setpoint(VelocityNed((1.0, 0.0, 0.0)))
    assert fake.ignored_setpoints == 1  # not avoiding yet
    assert (await link.enter_avoidance()).state is S.ACTIVE
    assert fake.mode == "GUIDED"
    link.set_setpoint(VelocityNed((1.0, 0.0, 0.0)))
    link.set_setpoint(PlaneGuidedTargets(course_deg=3.0))  # wrong kind for a copter
    assert len(fake.setpoints) == 1
    assert fake.ignored_setpoints == 2
    fake.autopilot_sets_mode("RTL")
    assert link.yielded
    assert (await link.enter_avoidance()).state is S.YIELDED
    link.end_encounter()
    fake.autopilot_sets_mode("AUTO")
    assert (await link.enter_avoidance()).state is S.ACTIVE
    assert (await link.end_avoidance()).state is S.IDLE
    assert any(isinstance(e, AvoidanceChanged) and e.state is S.YIELDED for e in seen)
    fake.refuse_modes.add("GUIDED")
    out = await link.enter_avoidance()
    assert out.state is S.IDLE
    assert "DENIED" in out.reason
    await link.close()
    assert fake.closed


def test_fake_events_iterator() -> None:
    async def run() -> list[object]:
        fake = FakeAutopilotLink(firmware=Firmware.PX4)
        got: list[object] = []

        async def reader() -> None:
            async for ev in fake.events():
                got.append(ev)
                if len(got) == 3:
                    return

        task = asyncio.create_task(reader())
        await asyncio.sleep(0)
        await fake.enter_avoidance()
        await asyncio.wait_for(task, 1.0)
        return got

    got = asyncio.run(run())
    assert [type(e).__name__ for e in got] == [
        "AvoidanceChanged",
        "AvoidanceChanged",
        "ModeChanged",
    ]
