"""The ground station's tick log: written by the core's inputs and outputs, replayed bit for bit."""

from __future__ import annotations

from pathlib import Path

import msgspec
import pytest
from gcs_helpers import DT_S, FLEET, Aircraft, gcs_config, now_ns, three_ship

from swarm_ca.cli import main as cli_main
from swarm_ca.gcs.replay import replay_gcs
from swarm_ca.gcs.shell import GcsShell
from swarm_ca.gcs.tick import GcsCore, GcsTickInput
from swarm_ca.gcs.ticklog import GcsLogTick, GcsTickLogWriter, is_gcs_log, read_gcs_log
from swarm_ca.io.bus import InMemoryNetwork
from swarm_ca.io.keys import Category, data_key
from swarm_ca.io.messages import Encoder
from swarm_ca.io.recordlog import RecordWriter


def _fly(path: Path, ticks: int = 300) -> GcsCore:
    """A ground station deciding for a three-ship flying straight through; 3 is bridged."""
    fleet: list[Aircraft] = three_ship()
    core = GcsCore(gcs_config(), session=900)
    log = GcsTickLogWriter(path)
    log.header(core.config, core.session)
    encoders = {a.vehicle_id: Encoder(sender_id=a.vehicle_id, session=a.vehicle_id) for a in fleet}
    for k in range(ticks):
        t = k * DT_S
        samples = [a.state_sample(encoders[a.vehicle_id], t) for a in fleet if a.vehicle_id != 3]
        bridged = [a.bridged(t) for a in fleet if a.vehicle_id == 3]
        inp = GcsTickInput(now_ns=now_ns(t), samples=samples, bridged=bridged)
        log.tick(inp, core.tick(inp))
        for a in fleet:
            a.pos_enu_m = a.pos_enu_m + a.vel_enu_mps * DT_S
    log.close()
    return core


def test_a_ground_station_log_replays_bit_for_bit(tmp_path: Path) -> None:
    path = tmp_path / "gcs.tlog"
    _fly(path)
    assert is_gcs_log(path)
    res = replay_gcs(path)
    assert (res.ticks, res.mismatches, res.first_mismatch) == (300, 0, None)
    assert res.conflict_ticks > 20


def test_a_changed_command_is_found(tmp_path: Path) -> None:
    path = tmp_path / "gcs.tlog"
    _fly(path, ticks=200)
    records = list(read_gcs_log(path))
    k = next(
        i
        for i, r in enumerate(records)
        if isinstance(r, GcsLogTick) and r.commands and any(c.in_conflict for c in r.commands)
    )
    tick = records[k]
    assert isinstance(tick, GcsLogTick)
    first = msgspec.structs.replace(tick.commands[0], course_rate_radps=0.123)
    records[k] = msgspec.structs.replace(tick, commands=[first, *tick.commands[1:]])
    tampered = tmp_path / "tampered.tlog"
    out = RecordWriter(tampered)
    for r in records:
        out.write(msgspec.msgpack.encode(r))
    out.close()
    res = replay_gcs(tampered)
    assert (res.mismatches, res.first_mismatch) == (1, k - 1)


def test_swarm_ca_replay_tells_the_two_logs_apart(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "gcs.tlog"
    _fly(path, ticks=50)
    assert cli_main(["replay", str(path)]) == 0
    assert "50 ground-station ticks replayed" in capsys.readouterr().out
    bad = tmp_path / "garbage.tlog"
    bad.write_bytes(b"\x05\x00\x00\x00hello")
    assert cli_main(["replay", str(bad)]) == 2


class _Clock:
    def __init__(self) -> None:
        self.t_s = 0.0

    def utc_ns(self) -> int:
        return now_ns(self.t_s)

    def monotonic_s(self) -> float:
        return self.t_s


@pytest.mark.asyncio
async def test_the_shell_writes_a_log_when_configured(tmp_path: Path) -> None:
    clock = _Clock()
    net = InMemoryNetwork(clock_ns=clock.utc_ns)
    path = tmp_path / "logs" / "gcs.tlog"
    shell = GcsShell(gcs_config(log=path), net.bus(fleet=FLEET), clock=clock)
    fleet = three_ship()
    encoders = {a.vehicle_id: Encoder(sender_id=a.vehicle_id, session=a.vehicle_id) for a in fleet}
    for k in range(300):
        clock.t_s = t = k * DT_S
        for a in fleet:
            state = a.state(encoders[a.vehicle_id], t)
            net.inject(data_key(FLEET, Category.STATE, a.vehicle_id), msgspec.msgpack.encode(state))
            a.pos_enu_m = a.pos_enu_m + a.vel_enu_mps * DT_S
        shell.step()
    await shell.close()
    res = replay_gcs(path)
    assert (res.ticks, res.mismatches) == (300, 0)
    assert res.conflict_ticks > 0
