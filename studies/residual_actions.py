"""How much of its bound a trained residual uses (issue 32): its actions on validation fields.

The residual's action is a foot z correction per leg of ``residual_limit_m * a``, a in [-1, 1]
(docs/ENV_CARD.md). If the trained policies sit at the bound, the bound limits what they can
correct; if they use a small part of it, it does not. This runs each policy on the validation
pool's random fields (10000-, never the test pool) through the evaluation's own environment
settings (``PolicySpec.env_overrides``, the policy's action repeat) and reports, over the
decisions: mean |a|, the RMS correction per leg [mm], the fraction of decisions with any leg at
|a| >= 0.95, and the 99th percentile of |a|.

    PYTHONPATH=. python studies/residual_actions.py ppo_residual_walking --fields 4 --backend mujoco
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from _report import add_out, tee

from hexapod_gym.terrain.seeds import VALIDATION_SEEDS

#: The first validation field (the validation pool, never reported: hexapod_gym.terrain.seeds).
FIRST_VALIDATION_FIELD = VALIDATION_SEEDS[0]


def actions_of(policy_name: str, seed: int, backend: str, walk_s: float) -> tuple[np.ndarray, float]:
    """(decisions, 6) actions of ``policy_name`` walking validation field ``seed``, and the
    residual bound [m] it ran with."""
    import gymnasium as gym

    import hexapod_gym  # noqa: F401  (registers the env)
    from hexapod_gym.episode.experiments import get_experiment
    from hexapod_gym.policies import make_policy, resolve

    spec = resolve(policy_name)
    if spec.kind != "trained":
        raise SystemExit(f"{policy_name} is not a trained residual (kind {spec.kind!r})")
    kw = {"task": "walk_random_blocks", "terrain_seed": seed, "episode_seconds": walk_s,
          "backend": backend}
    kw.update(spec.env_overrides(kw))
    env = gym.make("PhantomXPosture-v0", **kw)
    try:
        mode = get_experiment(kw["task"]).episodic.params
        policy = make_policy(spec, env.action_space.shape, mode)
        obs, _ = env.reset(seed=seed)
        out, n, done = [], 0, False
        while not done:
            if n % spec.action_repeat == 0:
                action = policy(obs)
                out.append(np.clip(action, -1.0, 1.0))
            obs, _, terminated, truncated, _ = env.step(action)
            n += 1
            done = terminated or truncated
        limit = float(env.unwrapped.config.residual_limit_m)
    finally:
        env.close()
    return np.asarray(out), limit


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", help="trained residuals (names or paths)")
    ap.add_argument("--fields", type=int, default=4, help="validation fields (default 4)")
    ap.add_argument("--backend", default="mujoco", choices=("sim", "mujoco"))
    ap.add_argument("--walk-s", type=float, default=20.0, help="walk per field [s]")
    add_out(ap, "residual_actions")
    args = ap.parse_args(argv)
    if not 1 <= args.fields <= len(VALIDATION_SEEDS):
        ap.error(f"--fields must be in 1..{len(VALIDATION_SEEDS)} (the validation pool)")
    with tee(args.out, "report.md"):
        print(f"Residual actions on validation fields {FIRST_VALIDATION_FIELD}-"
              f"{FIRST_VALIDATION_FIELD + args.fields - 1} ({args.backend}, {args.walk_s:g} s "
              "walks); a in [-1, 1], the correction residual_limit_m * a per leg "
              "(RR, RM, RF, LR, LM, LF).\n")
        print("| policy | decisions | bound [mm] | mean abs(a) | 99th pct abs(a) | decisions with a leg at abs(a) >= 0.95 | RMS correction per leg [mm] |")
        print("|---|---|---|---|---|---|---|")
        summary = {}
        for name in args.policies:
            runs = [actions_of(name, FIRST_VALIDATION_FIELD + i, args.backend, args.walk_s)
                    for i in range(args.fields)]
            a = np.concatenate([r[0] for r in runs])
            limit_mm = 1000.0 * runs[0][1]
            absa = np.abs(a)
            sat = float(np.mean(absa.max(axis=1) >= 0.95))
            rms_leg = limit_mm * np.sqrt(np.mean(a ** 2, axis=0))
            summary[name] = {"decisions": len(a), "bound_mm": limit_mm,
                             "mean_abs_a": float(absa.mean()),
                             "p99_abs_a": float(np.percentile(absa, 99)),
                             "saturated_fraction": sat, "rms_correction_mm": rms_leg.tolist()}
            print(f"| {name} | {len(a)} | {limit_mm:.0f} | {absa.mean():.3f} | "
                  f"{np.percentile(absa, 99):.3f} | {100 * sat:.1f} % | "
                  + " / ".join(f"{v:.2f}" for v in rms_leg) + " |")
        (args.out / "residual_actions.json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
