"""Memory over a long episode: ``python -m hexapod_gym.perf.memory [--seconds 1800]``.

Walks on flat ground for ``--seconds`` of simulated time with the classical controller (the
env's default ``keep_trace``: no per-period trace beyond 10 minutes) and prints the process's
resident memory after the warm-up minute and every further simulated minute, and the growth.
"""

from __future__ import annotations

import argparse


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return 0.0
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hexapod_gym.perf.memory",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1800.0, help="simulated time [s] (> 60)")
    ap.add_argument("--keep-trace", choices=("auto", "yes", "no"), default="auto")
    args = ap.parse_args(argv)
    if not args.seconds > 60:
        ap.error("--seconds must be more than the 60 s warm-up")
    import gymnasium as gym
    import numpy as np

    import hexapod_gym.envs  # noqa: F401 - registers the env

    keep = {"auto": None, "yes": True, "no": False}[args.keep_trace]
    env = gym.make("PhantomXPosture-v0", task="walk_flat", episode_seconds=args.seconds,
                   keep_trace=keep)
    env.reset(seed=0)
    dt = env.unwrapped.dt
    per_minute = round(60.0 / dt)
    action = np.zeros(6, np.float32)
    n, done, warm = 0, False, None
    while not done:
        _, _, term, trunc, _ = env.step(action)
        n += 1
        done = term or trunc
        if n % per_minute == 0:
            mb = rss_mb()
            warm = mb if warm is None else warm
            print(f"{n * dt / 60:5.1f} min simulated: {mb:7.1f} MB resident "
                  f"({mb - warm:+.1f} MB since the first minute)", flush=True)
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
