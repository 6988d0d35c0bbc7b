"""The pymavlink link over a serial line: a pseudo-terminal to an in-process simulated vehicle."""

from __future__ import annotations

import asyncio
import contextlib
import os
import select
import threading
import time
import tty

import pytest
from autopilot_helpers import PERSONALITY, vehicle

from swarm_ca.io.autopilot import AvoidanceState, Firmware, VelocityNed, open_link

pytestmark = pytest.mark.integration


class PtyVehicle:
    """A vehicle core on the master side of a pty, pumped by a thread."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.device = os.ttyname(slave)
        self._slave = slave
        self.core = vehicle(PERSONALITY["copter"], now_s=time.monotonic())
        self._stop = False
        self._thread = threading.Thread(target=self._pump, daemon=True)

    def _pump(self) -> None:
        while not self._stop:
            ready, _, _ = select.select([self.master], [], [], 0.005)
            now = time.monotonic()
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    data = b""
                if data:
                    self.core.receive_data(data, now)
            self.core.advance(now)
            out = self.core.data_to_send(now)
            if out:
                with contextlib.suppress(OSError):
                    os.write(self.master, b"".join(out))

    def __enter__(self) -> PtyVehicle:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop = True
        self._thread.join(2.0)
        os.close(self.master)
        os.close(self._slave)


def test_serial_device_comma_baud() -> None:
    with PtyVehicle() as pv:
        asyncio.run(_serial(f"{pv.device},57600", pv))


async def _serial(url: str, pv: PtyVehicle) -> None:
    link = await open_link(url, timeout_s=10.0)
    try:
        assert link.firmware is Firmware.ARDUCOPTER
        for _ in range(100):
            if link.telemetry() is not None:
                break
            await asyncio.sleep(0.05)
        assert link.telemetry() is not None
        link.set_setpoint(VelocityNed((1.0, 0.0, 0.0)))
        assert (await link.enter_avoidance()).state is AvoidanceState.ACTIVE
        for _ in range(10):
            link.set_setpoint(VelocityNed((1.0, 0.0, 0.0)))
            await asyncio.sleep(0.1)
        assert pv.core.mode_name == "GUIDED"
        assert (await link.end_avoidance()).state is AvoidanceState.IDLE
        assert pv.core.mode_name == "AUTO"
    finally:
        await link.close()
