"""Render the robot doing an experiment: ``python -m hexapod_gym.tools.render``.

Runs the env (the classical controller, zero residual) with ``render_mode="rgb_array"`` and
writes the frames at the requested times side by side into one PNG (the README's picture of
the robot crossing the Table E.1 field is made this way), and optionally every frame as a GIF.

    python -m hexapod_gym.tools.render --times 3 8 13 --size 360 270 --out OUT

with OUT ``docs/reports/render/table_e1_walk.png`` made the README's picture.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np


def render_frames(task: str, times_s: list[float], width_px: int, height_px: int,
                  seed: int = 0, camera_distance_m: float = 0.9,
                  every_s: float | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(frames at ``times_s``, frames every ``every_s`` [s] for an animation, or [])."""
    import hexapod_gym.envs  # noqa: F401 - registers the env

    if not times_s or min(times_s) < 0:
        raise ValueError(f"times must be >= 0 seconds, got {times_s}")
    env = gym.make("PhantomXPosture-v0", task=task, render_mode="rgb_array",
                   render_width=width_px, render_height=height_px,
                   camera_distance_m=camera_distance_m, episode_seconds=max(times_s) + 0.02)
    try:
        env.reset(seed=seed)
        dt = env.unwrapped.dt
        want = {round(t / dt) for t in times_s}
        step_every = None if every_s is None else max(1, round(every_s / dt))
        stills, anim = [], []
        for k in range(max(want) + 1):
            if k in want:
                stills.append(env.render())
            if step_every is not None and k % step_every == 0:
                anim.append(env.render())
            _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
            if term or trunc:
                break
    finally:
        env.close()
    return stills, anim


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(prog="python -m hexapod_gym.tools.render",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="walk_table_e1", help="an experiment of the registry")
    ap.add_argument("--times", type=float, nargs="+", default=[2.0, 7.0, 12.0],
                    help="times of the stills [s]")
    ap.add_argument("--size", type=int, nargs=2, default=[400, 300], metavar=("W", "H"))
    ap.add_argument("--distance", type=float, default=0.9, help="camera distance [m]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results") / "render.png")
    ap.add_argument("--gif", type=Path, default=None, help="also write an animation here")
    args = ap.parse_args(argv)
    if min(args.size) < 16:
        ap.error("--size must be at least 16 x 16 px")
    stills, anim = render_frames(args.task, args.times, args.size[0], args.size[1], args.seed,
                                 args.distance, every_s=0.1 if args.gif else None)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.out.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(args.out, np.concatenate(stills, axis=1))
    print(f"wrote {args.out} ({len(stills)} frames)")
    if args.gif:
        from PIL import Image

        frames = [Image.fromarray(f) for f in anim]
        frames[0].save(args.gif, save_all=True, append_images=frames[1:], duration=100, loop=0)
        print(f"wrote {args.gif} ({len(frames)} frames)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
