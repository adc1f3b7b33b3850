"""What every joint-torque estimator returns per 200 Hz tick (HSR-Force, GMO-SI, the oracle)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class EstimatorOutput:
    tau_ext_nm: np.ndarray  # (6,) arm joints, the ground-truth convention (gt_tau_ext); NaN when invalid
    alpha: float  # HSR-Force's gate weight on the state expert (0 for the others)
    valid: bool
