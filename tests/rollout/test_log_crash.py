"""A killed run's log opens in the standard MCAP reader up to its last message, and a corrupt
chunk costs only that chunk: read_log and ``hexapod-gym plot`` skip it and say so."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import mcap  # noqa: F401
from mcap.reader import make_reader

from hexapod_gym.rollout.log import EVENT_TOPIC, TICK_TOPIC, McapLogger, read_log
from hexapod_gym.rollout.log import main as plot_main

ROOT = Path(__file__).resolve().parents[2]


def _std_messages(path) -> list:
    with open(path, "rb") as f:
        return list(make_reader(f).iter_messages())


def test_sigkilled_rollout_log_opens_in_the_standard_reader(tmp_path):
    log = tmp_path / "killed.mcap"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.Popen([sys.executable, "-m", "hexapod_gym.rollout.run", "--backend", "emulated",
                          "--lockstep", "--seconds", "60", "--log", str(log)],
                         stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env, cwd=ROOT)
    err = b""
    t_end = time.monotonic() + 60
    while b"rollout: control" not in err and time.monotonic() < t_end:
        err += os.read(p.stderr.fileno(), 4096)
    # some ticks into the run: wait for them in the log itself, not for a time (a loaded
    # machine runs the lockstep loop slower)
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end:
        try:
            ticks = sum(ch.topic == TICK_TOPIC for _s, ch, _m in _std_messages(log))
        except Exception:  # noqa: BLE001 (a log mid-write may not parse yet)
            ticks = 0
        if ticks > 10:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    msgs = _std_messages(log)  # old writer: RecordLengthLimitExceeded
    topics = [ch.topic for _s, ch, _m in msgs]
    assert topics.count(TICK_TOPIC) > 5 and "/hexapod/meta" in topics
    got = read_log(log)
    assert len(got[TICK_TOPIC]) == topics.count(TICK_TOPIC)
    assert [t["tick"] for t in got[TICK_TOPIC]] == list(range(len(got[TICK_TOPIC])))


def _chunks(data: bytes) -> list[int]:
    pos, out = 8, []
    while pos + 9 <= len(data):
        n = int.from_bytes(data[pos + 1 : pos + 9], "little")
        if data[pos] == 0x06:
            out.append(pos)
        pos += 9 + n
    return out


def test_corrupt_chunk_is_skipped_and_reported(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    with McapLogger(path) as lg:
        lg.meta(backend="sim", policy="classical")
        for k in range(20):
            lg.tick({"tick": k, "t": 0.01 * k, "roll_deg": 0.0, "pitch_deg": 0.0, "height_m": 0.12,
                     "foot_forces_n": [[0, 0, 4.0]] * 6, "phase": "control"})
        lg.event(0.2, "stop", "completed")
    data = bytearray(path.read_bytes())
    c = _chunks(bytes(data))[5]  # the 5th tick's chunk
    data[c + 9 + 60] ^= 0xFF  # inside its records
    path.write_bytes(bytes(data))
    problems: list[str] = []
    got = read_log(path, problems)
    assert len(got[TICK_TOPIC]) == 19 and got[EVENT_TOPIC][-1]["event"] == "stop"
    assert len(problems) == 1 and "unreadable chunk" in problems[0]
    assert plot_main([str(path), "-o", str(tmp_path / "p.png")]) == 0
    out = capsys.readouterr()
    assert "unreadable chunk" in out.err and "1 unreadable part(s) skipped" in out.out
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_plot_of_a_non_mcap_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    assert plot_main([str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {bad}: not an MCAP file (no MCAP magic at the start)"]
