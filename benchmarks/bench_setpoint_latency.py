"""Decision-to-setpoint latency of the autopilot link against a simulated vehicle over UDP.

Starts ``python -m sim.vehicle`` (copter by default) on a loopback UDP port, opens the pymavlink
link to it, enters avoidance and hands over a new setpoint at ``--rate-hz`` for
``--duration-s``; prints the p50/p99/max of the time from :meth:`set_setpoint` to the end of the
first transport write carrying it (the streamer's measurement), and the vehicle's confirmation
that it flies GUIDED. Target: p99 <= 5 ms.

    python benchmarks/bench_setpoint_latency.py [--personality copter|plane|px4]
        [--rate-hz 10] [--duration-s 20] [--backend pymavlink|mavsdk]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import time

from sim.vehicle.spawn import VehicleProcess, free_port
from swarm_ca.io.autopilot import (
    AvoidanceState,
    Firmware,
    OwnState,
    open_link,
    setpoint_for,
)


async def run(args: argparse.Namespace) -> int:
    port = free_port()
    mode = "udpout" if args.backend == "mavsdk" else "udpin"
    vehicle = VehicleProcess(
        [
            "--personality",
            args.personality,
            "--mavlink",
            f"{mode}:127.0.0.1:{port}",
            "--leg",
            "35,-117,90,5000",
            "--start-in-auto",
        ]
    )
    vehicle.start()
    try:
        url = (
            f"mavsdk+udpin:127.0.0.1:{port}"
            if args.backend == "mavsdk"
            else f"udpout:127.0.0.1:{port}"
        )
        link = await open_link(url, timeout_s=20.0)
        try:
            while link.telemetry() is None:
                await asyncio.sleep(0.05)
            fw = link.firmware
            own = OwnState(course_rad=0.0, fpa_rad=0.0, speed_mps=14.0, alt_rel_home_m=50.0)
            link.set_setpoint(setpoint_for(fw, own))
            out = await link.enter_avoidance()
            if out.state is not AvoidanceState.ACTIVE:
                print(f"could not enter avoidance: {out.reason}", file=sys.stderr)
                return 1
            period = 1.0 / args.rate_hz
            t_next = time.monotonic()
            end = t_next + args.duration_s
            k = 0
            while time.monotonic() < end:
                # A new decision every tick: a slowly turning course.
                rate = 0.1 * math.sin(0.2 * k * period)
                link.set_setpoint(setpoint_for(fw, own, course_rate_radps=rate, lead_s=1.0))
                k += 1
                t_next += period
                await asyncio.sleep(max(0.0, t_next - time.monotonic()))
            await link.end_avoidance()
            stats = link.latency()
            s = stats.summary()
            tel = link.telemetry()
            print(
                f"setpoint latency ({args.backend}, {fw.value}, UDP loopback, "
                f"{args.rate_hz:g} Hz, {int(s['count'])} setpoints): "
                f"p50 {s['p50_s'] * 1e3:.3f} ms  p99 {s['p99_s'] * 1e3:.3f} ms  "
                f"max {s['max_s'] * 1e3:.3f} ms  superseded {stats.superseded}"
            )
            print(f"vehicle mode after hand-back: {tel.mode if tel else '?'}")
            ok = s["p99_s"] <= 0.005
            print("target p99 <= 5 ms:", "met" if ok else "MISSED")
            if fw is Firmware.UNKNOWN:
                return 1
            return 0
        finally:
            await link.close()
    finally:
        vehicle.stop()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--personality", choices=["copter", "plane", "px4"], default="copter")
    p.add_argument("--backend", choices=["pymavlink", "mavsdk"], default="pymavlink")
    p.add_argument("--rate-hz", type=float, default=10.0)
    p.add_argument("--duration-s", type=float, default=20.0)
    return asyncio.run(run(p.parse_args(argv)))


if __name__ == "__main__":
    sys.exit(main())
