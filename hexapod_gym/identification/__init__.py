"""Plant identification: measure the standing force loop's plant on the robot or the simulator.

* :mod:`~hexapod_gym.identification.protocol` - the tripod see-saw experiment, through the servo
  interface only (a rollout policy on the real robot);
* :mod:`~hexapod_gym.identification.fit` - tripod-mode stiffness, compliance slope, servo sag, step-response dead
  time and time constant, and the predicted stability of the standing controller's force loop;
* :mod:`~hexapod_gym.identification.plant_search` - ``hexapod-gym identify-plant``: the search
  over the simulator's plant knobs, against the dissertation's figures
  (:mod:`~hexapod_gym.identification.figures`), a robot's see-saw records
  (:mod:`~hexapod_gym.identification.record_objective`) or its rollout logs
  (:mod:`~hexapod_gym.identification.log_objective`).

``python -m hexapod_gym.identification --backend real --config robot.yaml`` runs it on the robot and
prints it beside the simulated factory AX-12A (SPEC §3 / issue 3: the dissertation's standing
gains chatter on the simulated plant; this measures whether the real one differs).
"""

from hexapod_gym.identification.fit import (
    PlantFeatures,
    extract_features,
    force_loop_spectral_radius,
    max_stable_gain,
)
from hexapod_gym.identification.protocol import (
    IdentificationPolicy,
    IdentificationProtocol,
    IdentificationRecord,
    run_identification,
)

__all__ = [
    "IdentificationPolicy",
    "IdentificationProtocol",
    "IdentificationRecord",
    "PlantFeatures",
    "extract_features",
    "force_loop_spectral_radius",
    "max_stable_gain",
    "run_identification",
]
