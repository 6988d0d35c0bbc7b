"""A vehicle agent stand-in for the integration tests, run as a separate process.

It opens a ``ZenohBus`` client, declares ``alive/agent/{id}``, prints ``ready`` and publishes its
``VehicleState`` at 10 Hz until killed. On SIGUSR1 it prints ``hanging`` and stops in a loop
that never returns to asyncio: a hung interpreter whose Zenoh threads run on.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import time

from swarm_ca.io.bus import ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Encoder, VehicleState


async def run(args: argparse.Namespace) -> None:
    config = BusConfig(mode="client", connect=(args.connect,), lease_ms=args.lease_ms)
    bus = await ZenohBus.open(fleet=args.fleet, config=config)
    bus.declare_presence(role="agent", entity_id=args.id)
    encoder = Encoder(sender_id=args.id)
    hang = False

    def on_usr1(signum: int, frame: object) -> None:
        nonlocal hang
        hang = True

    signal.signal(signal.SIGUSR1, on_usr1)
    print("ready", flush=True)
    while True:
        message = VehicleState(
            stamp_ns=time.time_ns(),
            vehicle_id=args.id,
            lat_deg=39.78,
            lon_deg=-84.05,
            alt_msl_m=300.0,
            vel_ned_mps=(20.0, 0.0, 0.0),
        )
        bus.publish(encoder.encode(message), category=Category.STATE, entity_id=args.id)
        if hang:
            print("hanging", flush=True)
            while True:  # hung: the loop never runs again, the process stays alive
                time.sleep(0.001)
        await asyncio.sleep(0.1)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--fleet", default="alpha")
    parser.add_argument("--id", type=int, default=42)
    parser.add_argument("--lease-ms", type=int, default=1000)
    asyncio.run(run(parser.parse_args()))


if __name__ == "__main__":
    main()
