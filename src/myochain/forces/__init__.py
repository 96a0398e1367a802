"""Internal forces from recordings (eqs. 5, 7 and joint input-state estimation) and
verification of the model (paper, sections 4-5; DESIGN.md sections 5-6).

Only the four nodal forces ``f1..f4`` are fixed by the motion. :func:`invert` recovers them
and the element forces of the balanced model (eq. 5), of the unbalanced model (eq. 7, with
an explicit closure for P2), or of the joint Kalman smoother; :func:`verify` simulates the
model with the estimated forces and compares it with the recording and the EMG.
"""

from .balance import BalanceSpan, BalanceTest, balance_test, imbalance
from .closures import emg_closure, emg_envelope, least_imbalance
from .inversion import MODELS, invert
from .joint import JointEstimate, JointOptions, joint_estimate
from .metrics import nrmse, r_squared, rmse
from .nodal import (
    BALANCED_MAP,
    UNBALANCED_MAP,
    RankDiagnosis,
    balanced_least_squares,
    nodal_forces_from_kinematics,
    unbalanced_rank,
)
from .result import InternalForces
from .verification import EMGComparison, SignalFit, Verification, verify

__all__ = [
    "BALANCED_MAP",
    "BalanceSpan",
    "BalanceTest",
    "EMGComparison",
    "InternalForces",
    "JointEstimate",
    "JointOptions",
    "MODELS",
    "RankDiagnosis",
    "SignalFit",
    "UNBALANCED_MAP",
    "Verification",
    "balance_test",
    "balanced_least_squares",
    "emg_closure",
    "emg_envelope",
    "imbalance",
    "invert",
    "joint_estimate",
    "least_imbalance",
    "nodal_forces_from_kinematics",
    "nrmse",
    "r_squared",
    "rmse",
    "unbalanced_rank",
    "verify",
]
