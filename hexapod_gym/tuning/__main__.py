"""``python -m hexapod_gym.tuning`` = ``hexapod-gym tune``."""

from hexapod_gym.tuning.cli import main

raise SystemExit(main())
