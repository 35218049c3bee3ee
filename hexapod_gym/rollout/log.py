"""Per-tick rollout log in MCAP (readable by Foxglove and the ``mcap`` library), and its plot.

Every message is JSON (``message_encoding="json"``) with a JSON Schema per channel
(``schema encoding="jsonschema"``), the combination Foxglove decodes without plugins:

* ``/hexapod/meta`` - once at the start: backend, policy, config file, control period.
* ``/hexapod/tick`` - every control tick: phase, command, goal ticks sent and those the policy
  asked for, present ticks and their validity, IMU quaternion / rate / validity, roll, pitch and
  height, foot forces and their validity, cumulative invalid-reading counters, loop timing.
* ``/hexapod/event`` - torque on/off, stand-up, sit-down, safety stops, errors.

The log is written incrementally: the writer closes a chunk and flushes the file every
``flush_every`` ticks (1 by default), so a run that dies (Ctrl-C, a disconnect, a crash) leaves
a file readable up to the last flushed tick; :func:`read_log` reads such a file (no footer) too.
``python -m hexapod_gym.rollout.log plot LOG.mcap -o fig.png`` (or ``hexapod-gym plot``) draws the
posture against time.
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

TICK_TOPIC = "/hexapod/tick"
EVENT_TOPIC = "/hexapod/event"
META_TOPIC = "/hexapod/meta"

_NUM_ARRAY = {"type": "array", "items": {"type": ["number", "null"]}}
_BOOL_ARRAY = {"type": "array", "items": {"type": "boolean"}}

TICK_SCHEMA: dict[str, Any] = {
    "title": "hexapod_gym.Tick",
    "description": "One control tick of a hexapod_gym rollout (angles in deg, lengths in m, "
                   "forces in N, times in s, servo positions in ticks).",
    "type": "object",
    "properties": {
        "tick": {"type": "integer"},
        "t": {"type": "number", "description": "backend clock [s]"},
        "phase": {"type": "string", "description": "dry_run, stand_up, control, sit_down"},
        "command": _NUM_ARRAY,
        "goal_ticks": {"type": ["array", "null"], "items": {"type": "integer"}},
        "policy_goal_ticks": {"type": ["array", "null"], "items": {"type": "integer"}},
        "goal_clamped": {"type": "integer", "description": "servos clamped or slew-limited"},
        "present_ticks": {"type": "array", "items": {"type": "integer"}},
        "present_valid": _BOOL_ARRAY,
        "imu_quaternion_wxyz": _NUM_ARRAY,
        "imu_rate_rad_s": _NUM_ARRAY,
        "imu_valid": {"type": "boolean"},
        "roll_deg": {"type": "number"},
        "pitch_deg": {"type": "number"},
        "height_m": {"type": ["number", "null"]},
        "foot_forces_n": {"type": "array", "items": _NUM_ARRAY},
        "forces_valid": _BOOL_ARRAY,
        "invalid": {"type": "object", "description": "cumulative invalid-reading counters"},
        "loop": {"type": "object", "description": "dt_s (tick to tick), work_s, overrun_s"},
    },
}
EVENT_SCHEMA: dict[str, Any] = {
    "title": "hexapod_gym.Event",
    "type": "object",
    "properties": {
        "t": {"type": "number"},
        "event": {"type": "string"},
        "detail": {"type": "string"},
    },
}
META_SCHEMA: dict[str, Any] = {"title": "hexapod_gym.Meta", "type": "object"}


def _jsonable(x: Any) -> Any:
    """numpy -> lists, NaN/inf -> None (JSON has no NaN)."""
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


class McapLogger:
    """Writes the three channels to ``path``; use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | Path, flush_every: int = 1) -> None:
        try:
            from mcap.writer import Writer
        except ImportError as exc:  # pragma: no cover
            raise ImportError("MCAP logs need the mcap package: pip install 'hexapod_gym[real]'") from exc
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._w = Writer(self._f, chunk_size=256 * 1024)
        self._w.start(profile="", library="hexapod_gym")
        self._ch: dict[str, int] = {}
        for topic, schema in ((TICK_TOPIC, TICK_SCHEMA), (EVENT_TOPIC, EVENT_SCHEMA), (META_TOPIC, META_SCHEMA)):
            sid = self._w.register_schema(
                name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
            )
            self._ch[topic] = self._w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self.flush_every = max(1, int(flush_every))
        self._n = 0
        self._seq = 0
        self._closed = False
        self._w.flush()

    def _write(self, topic: str, msg: dict) -> None:
        if self._closed:
            return
        now_ns = time.time_ns()
        self._seq += 1
        self._w.add_message(
            channel_id=self._ch[topic],
            log_time=now_ns,
            publish_time=now_ns,
            data=json.dumps(_jsonable(msg), separators=(",", ":")).encode(),
            sequence=self._seq,
        )

    def meta(self, **info: Any) -> None:
        self._write(META_TOPIC, info)
        self._w.flush()

    def event(self, t_s: float, event: str, detail: str = "") -> None:
        self._write(EVENT_TOPIC, {"t": t_s, "event": event, "detail": detail})
        self._w.flush()

    def tick(self, msg: dict) -> None:
        self._write(TICK_TOPIC, msg)
        self._n += 1
        if self._n % self.flush_every == 0:
            self._w.flush()

    @property
    def ticks_written(self) -> int:
        return self._n

    def close(self) -> None:
        """Finish the file (summary, footer); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._w.finish()
        finally:
            self._f.close()

    def __enter__(self) -> McapLogger:  # noqa: PYI034 (py3.10 has no typing.Self)
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def iter_log(path: str | Path) -> Iterator[tuple[str, dict]]:
    """(topic, message) of every message in order; stops quietly at a truncated end."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, record_size_limit=1 << 28)
        try:
            for rec in reader.records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    yield channels.get(rec.channel_id, "?"), json.loads(rec.data)
        except (McapError, EOFError, ValueError, OSError, struct.error):
            return  # a truncated tail (run killed mid-write): what came before is complete


def read_log(path: str | Path) -> dict[str, list[dict]]:
    """All messages of a log, by topic."""
    out: dict[str, list[dict]] = {TICK_TOPIC: [], EVENT_TOPIC: [], META_TOPIC: []}
    for topic, msg in iter_log(path):
        out.setdefault(topic, []).append(msg)
    return out


def plot_log(path: str | Path, out_png: str | Path | None = None) -> Path:
    """Posture (roll, pitch, height) and foot forces against time, as a PNG (matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = read_log(path)
    ticks = log[TICK_TOPIC]
    if not ticks:
        raise ValueError(f"{path}: no {TICK_TOPIC} messages to plot")
    t = np.array([m["t"] for m in ticks], float)

    def col(key: str) -> np.ndarray:
        return np.array([np.nan if m.get(key) is None else m[key] for m in ticks], float)

    forces = np.array([[np.nan if v is None else v for v in
                        [f[2] if f is not None and f[2] is not None else None for f in m["foot_forces_n"]]]
                       for m in ticks], float)
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(t, col("roll_deg"), label="roll")
    ax[0].plot(t, col("pitch_deg"), label="pitch")
    ax[0].set_ylabel("angle [deg]")
    ax[0].legend(loc="upper right")
    ax[0].grid(True, alpha=0.3)
    ax[1].plot(t, 1e3 * col("height_m"), color="C2")
    ax[1].set_ylabel("height [mm]")
    ax[1].grid(True, alpha=0.3)
    from hexapod_gym.robot.geometry import LEG_NAMES

    for k, name in enumerate(LEG_NAMES):
        ax[2].plot(t, forces[:, k], label=name, lw=0.8)
    ax[2].set_ylabel("foot force z [N]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(loc="upper right", ncol=6, fontsize=7)
    ax[2].grid(True, alpha=0.3)
    phases = [m.get("phase", "") for m in ticks]
    for k in range(1, len(phases)):
        if phases[k] != phases[k - 1]:
            for a in ax:
                a.axvline(t[k], color="k", lw=0.5, ls=":")
    meta = log[META_TOPIC][0] if log[META_TOPIC] else {}
    stops = [e for e in log[EVENT_TOPIC] if e.get("event") == "stop"]
    title = f"{Path(path).name}: {meta.get('backend', '?')} / {meta.get('policy', '?')}"
    if stops:
        title += f" - stop: {stops[-1].get('detail', '')}"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(out_png) if out_png is not None else Path(path).with_suffix(".png")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    """``hexapod-gym plot LOG.mcap [-o out.png]``."""
    ap = argparse.ArgumentParser(prog="hexapod-gym plot", description="posture-vs-time figure of an MCAP rollout log")
    ap.add_argument("log", help="MCAP log written by hexapod-gym rollout --log")
    ap.add_argument("-o", "--out", help="PNG path (default: the log's name with .png)")
    args = ap.parse_args(argv)
    if not Path(args.log).is_file():
        ap.error(f"log file not found: {args.log}")
    out = plot_log(args.log, args.out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
