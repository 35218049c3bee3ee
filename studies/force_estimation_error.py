"""How wrong is the servo-feedback foot force estimate? (issue 18 item 3, §8.3.2)

    PYTHONPATH=. python studies/force_estimation_error.py [--scenarios ...] [--filter-hz 15]
        [--seconds S] [--out results/force_estimation_error]

Runs the sensor-based controller (``PhantomXPostureEnv(task)``, zero residual, so the reference
trajectory) and every control period compares, per leg, the foot force along the sensor axis
(what the controller uses) of

* ``truth``: the simulator's contact force on the foot (unfiltered) projected on the sensor axis;
* ``sensor``: the simulated OptoForce reading (15 Hz DAQ filter, noise);
* ``motor``: the static estimate from the model's exact motor torques (drive and back-EMF, no
  quantisation): what is left is gear friction, leg dynamics and the contact point's offset;
* ``load``: the estimate from the Present Load register (quantised drive, no back-EMF);
* ``position``: the estimate from goal - present through the compliance law;
* ``load_lp``: ``load`` through the first-order low-pass of ``--filter-hz``;
* ``load_emf``: ``load`` less the back-EMF of the speed from successive present ticks;
* ``load_emf_speed``: ``load`` less the back-EMF of the servo's speed quantised as the AX-12A's
  Present Speed register (0.111 rpm; the simulator's joint speed);

against ``truth``: RMS and max error, bias (mean error) and correlation, per leg and over the
stance samples (truth > 0.5 N) and all samples. Prints the tables, writes
results/force_estimation_error.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from hexapod_gym._tables import markdown_table

SCENARIOS = ("stand", "height_step", "roll_step", "pitch_step", "walk_table_e1")
ESTIMATES = ("sensor", "motor", "load", "position", "load_lp", "load_emf", "load_emf_speed")
LEGS = ("RR", "RM", "RF", "LR", "LM", "LF")
STANCE_N = 0.5


def collect(scenario: str, seconds: float | None, filter_hz: float) -> dict[str, np.ndarray]:
    """Per-period (T, 6) z forces of truth and each estimate for one scenario."""
    from hexapod_gym.control import force_estimation as fe
    from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
    from hexapod_gym.robot import ax12

    kw = {} if seconds is None else {"episode_seconds": seconds}
    env = PhantomXPostureEnv(scenario, **kw)
    out: dict[str, list] = {k: [] for k in ("truth",) + ESTIMATES}
    try:
        env.reset(seed=0)
        b = env.backend
        act = b.config.actuator
        alpha = -math.expm1(-2 * math.pi * filter_hz * b.control_period_s)
        lp = None
        prev = None
        zero = np.zeros(env.action_space.shape)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(zero)
            done = term or trunc
            axes = b.true_sensor_axes_world()
            truth = np.einsum("li,li->l", b.true_foot_forces_world_n(), axes)
            ticks = b.read_present_ticks()
            quat = b.read_imu().quaternion_wxyz
            _, q_true = b.true_base_pose()
            motor = fe.foot_forces_from_joint_torques(
                b.true_joint_angles_rad(), b.true_motor_torques_nm(), fe.gravity_body(q_true))
            load = fe.estimate_from_load(ticks, b.read_present_load(), quat, act)
            pos = fe.estimate_from_position(ticks, env.last_diagnostics.goal_ticks, quat, act)
            fz_load = load.foot_forces_sensor_n[:, 2]
            # back-EMF from the present-tick difference over the period (what any backend has)
            speed = None if prev is None else (ticks - prev) / b.control_period_s
            prev = ticks.copy()
            emf = fe.estimate_from_load(ticks, b.read_present_load(), quat, act, speed)
            # ... and from the servo's speed (AX-12A Present Speed, register 38: 0.111 rpm
            # units; here the simulator's joint speed quantised to them), tick direction
            w = b._sign * b._qd * ax12.TICKS_PER_RAD
            unit = ax12.MOVING_SPEED_UNIT_RAD_S * ax12.TICKS_PER_RAD
            emf_s = fe.estimate_from_load(ticks, b.read_present_load(), quat, act,
                                          np.rint(w / unit) * unit)
            out["load_emf"].append(emf.foot_forces_sensor_n[:, 2])
            out["load_emf_speed"].append(emf_s.foot_forces_sensor_n[:, 2])
            lp = fz_load.copy() if lp is None else lp + alpha * (fz_load - lp)
            out["truth"].append(truth)
            out["sensor"].append(b.read_foot_forces_n()[:, 2])
            out["motor"].append(motor.foot_forces_sensor_n[:, 2])
            out["load"].append(fz_load)
            out["position"].append(pos.foot_forces_sensor_n[:, 2])
            out["load_lp"].append(lp.copy())
    finally:
        env.close()
    return {k: np.asarray(v) for k, v in out.items()}


def stats(est: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    e = (est - truth)[mask]
    if e.size < 3:
        return {"rms_n": float("nan"), "max_n": float("nan"), "bias_n": float("nan"),
                "corr": float("nan")}
    a, t = est[mask], truth[mask]
    corr = float(np.corrcoef(a, t)[0, 1]) if np.std(a) > 0 and np.std(t) > 0 else float("nan")
    return {"rms_n": float(np.sqrt(np.mean(e**2))), "max_n": float(np.abs(e).max()),
            "bias_n": float(np.mean(e)), "corr": corr}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--filter-hz", type=float, default=15.0)
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--out", default="results/force_estimation_error")
    args = ap.parse_args(argv)
    result: dict = {}
    header = ["scenario", "estimate", "samples", "RMS [N]", "max [N]", "bias [N]", "corr",
              *(f"RMS {leg}" for leg in LEGS)]
    rows: list[list[str]] = []
    for sc in args.scenarios:
        d = collect(sc, args.seconds, args.filter_hz)
        truth = d["truth"]
        for name, mask_kind in [(n, m) for n in ESTIMATES for m in ("stance", "all")]:
            mask = truth > STANCE_N if mask_kind == "stance" else np.ones_like(truth, bool)
            overall = stats(d[name], truth, mask)
            per_leg = [stats(d[name][:, k], truth[:, k], mask[:, k]) for k in range(6)]
            result[f"{sc}/{name}/{mask_kind}"] = {"overall": overall, "per_leg": per_leg,
                                                  "samples": int(mask.sum())}
            rows.append([sc, f"{name} ({mask_kind})", str(int(mask.sum())),
                         f"{overall['rms_n']:.2f}", f"{overall['max_n']:.2f}",
                         f"{overall['bias_n']:+.2f}", f"{overall['corr']:.2f}",
                         *(f"{s['rms_n']:.2f}" for s in per_leg)])
        print(markdown_table(header, rows[-2 * len(ESTIMATES):]), flush=True)
    text = markdown_table(header, rows)
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"options": vars(args), "result": result},
                                                   indent=1))
    out.with_suffix(".md").write_text(f"filter_hz={args.filter_hz}, stance: truth > {STANCE_N} N"
                                      f"\n\n{text}\n")
    print(f"wrote {out}.json and {out}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
