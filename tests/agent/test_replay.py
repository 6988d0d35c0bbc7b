"""The tick log and `swarm-ca replay`: decisions reproduced bit for bit from logged inputs."""

from __future__ import annotations

from pathlib import Path

import msgspec
from agent_helpers import config, head_on, state_sample, tick_input

from swarm_ca.agent.replay import main as replay_main
from swarm_ca.agent.replay import replay
from swarm_ca.agent.tick import AgentCore
from swarm_ca.agent.ticklog import LogTick, TickLogWriter, read_log
from swarm_ca.io.messages import Encoder


def write_log(path: Path, ticks: int = 150) -> int:
    a, b = head_on(600.0)
    cfg = config(1)
    core = AgentCore(cfg, session=424242)
    log = TickLogWriter(path)
    log.header(cfg, core.session)
    enc = Encoder(sender_id=2, session=2)
    conflicts = 0
    for k in range(ticks):
        t = k * 0.1
        inp = tick_input(t, a, [state_sample(b, enc, t)])
        d = core.tick(inp).decision
        conflicts += d.in_conflict
        log.tick(inp, d)
    log.close()
    return conflicts


def test_replay_reproduces_every_decision(tmp_path: Path) -> None:
    path = tmp_path / "agent.tlog"
    conflicts = write_log(path)
    assert conflicts > 10
    res = replay(path)
    assert res.ticks == 150
    assert res.mismatches == 0
    assert res.conflict_ticks == conflicts
    assert replay_main([str(path)]) == 0


def test_replay_detects_a_changed_decision(tmp_path: Path) -> None:
    path = tmp_path / "agent.tlog"
    write_log(path)
    records = list(read_log(path))
    tampered = tmp_path / "tampered.tlog"
    with tampered.open("wb") as fh:
        for k, rec in enumerate(records):
            if isinstance(rec, LogTick) and k == 90:
                d = msgspec.structs.replace(
                    rec.decision, course_rate_radps=rec.decision.course_rate_radps + 1e-15
                )
                rec = LogTick(rec.input, d)
            data = msgspec.msgpack.encode(rec)
            fh.write(len(data).to_bytes(4, "little") + data)
    res = replay(tampered)
    assert res.mismatches == 1
    assert res.first_mismatch == 89
    assert replay_main([str(tampered)]) == 1


def test_a_truncated_log_replays_up_to_its_last_whole_record(tmp_path: Path) -> None:
    path = tmp_path / "agent.tlog"
    write_log(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: len(data) - 7])  # an agent killed mid-write
    res = replay(cut)
    assert res.ticks == 149
    assert res.mismatches == 0


def test_not_a_log_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(b"\x05\x00\x00\x00hello")
    assert replay_main([str(bad)]) == 2
