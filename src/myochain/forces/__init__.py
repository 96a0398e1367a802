"""Internal forces from recordings (eqs. 5, 7 and joint input-state estimation) and
verification of the model (paper, sections 4-5; the documentation's numerical notes).

Only the four nodal forces ``f1..f4`` are fixed by the motion. :func:`invert` recovers them
and the element forces of the balanced model (eq. 5), of the unbalanced model (eq. 7, with
an explicit closure for P2), or of the joint Kalman smoother; :func:`verify` simulates the
model with the estimated forces and compares it with the recording and the EMG.
"""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use; one name a line).
_EXPORTS = {
    "balance_test": ".balance",
    "balanced_least_squares": ".nodal",
    "BALANCED_MAP": ".nodal",
    "BalanceSpan": ".balance",
    "BalanceTest": ".balance",
    "emg_closure": ".closures",
    "emg_envelope": ".closures",
    "EMGComparison": ".verification",
    "imbalance": ".balance",
    "InnovationCheck": ".innovations",
    "check_innovations": ".innovations",
    "Observability": ".observability",
    "observability": ".observability",
    "ParameterQuality": ".quality",
    "parameter_quality": ".quality",
    "InternalForces": ".result",
    "invert": ".inversion",
    "auto_model": ".inversion",
    "joint_estimate": ".joint",
    "JointEstimate": ".joint",
    "JointOptions": ".joint",
    "least_imbalance": ".closures",
    "MODELS": ".inversion",
    "nodal_forces_from_kinematics": ".nodal",
    "nrmse": ".metrics",
    "r_squared": ".metrics",
    "RankDiagnosis": ".nodal",
    "rmse": ".metrics",
    "SignalFit": ".verification",
    "UNBALANCED_MAP": ".nodal",
    "unbalanced_rank": ".nodal",
    "Verification": ".verification",
    "verify": ".verification",
}

__all__ = [
    "BALANCED_MAP",
    "BalanceSpan",
    "BalanceTest",
    "EMGComparison",
    "InnovationCheck",
    "InternalForces",
    "JointEstimate",
    "JointOptions",
    "MODELS",
    "Observability",
    "ParameterQuality",
    "RankDiagnosis",
    "SignalFit",
    "UNBALANCED_MAP",
    "Verification",
    "auto_model",
    "balance_test",
    "balanced_least_squares",
    "check_innovations",
    "emg_closure",
    "emg_envelope",
    "imbalance",
    "invert",
    "joint_estimate",
    "least_imbalance",
    "nodal_forces_from_kinematics",
    "nrmse",
    "observability",
    "parameter_quality",
    "r_squared",
    "rmse",
    "unbalanced_rank",
    "verify",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
