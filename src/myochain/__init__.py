"""myochain: a skeletal muscle as a linear state-space system.

Wojnicz & Wittbrodt's five-part rheological muscle (two tendons, three active belly
parts) built as a named :class:`control.StateSpace`, simulated exactly, analysed as a
control engineer would, identified from marker recordings, and inverted for the internal
forces of its parts.
"""

from .admissible import AdmissibilityReport, Bounds, Violation, check_admissible
from .analysis import ConvolutionKernels, active_component, clamped_system, passive_component
from .batch import BatchResult, process_many
from .discretization import Discretization, discretize
from .errors import (
    IdentificationError,
    MyochainError,
    ParameterError,
    RecordingError,
    SignalNameError,
    TimeGridError,
)
from .forces import InternalForces, Verification, invert, verify
from .identification import (
    GreyboxResult,
    PaperResult,
    PiecewiseMuscle,
    greybox_identify,
    paper_identify,
    segment_recording,
    simulate_protocol,
    stepwise_protocol,
)
from .inputs import StepSignal, figure_c_inputs, sigma
from .io import (
    MarkerMap,
    Recording,
    read_any,
    read_c3d,
    read_json,
    read_recording,
    read_trc,
    write_csv,
    write_json,
)
from .kinematics import KinematicsResult, estimate_kinematics
from .model import Muscle
from .parameters import MuscleParameters
from .presets import figure_c
from .simulation import SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "AdmissibilityReport",
    "BatchResult",
    "Bounds",
    "ConvolutionKernels",
    "Discretization",
    "GreyboxResult",
    "IdentificationError",
    "InternalForces",
    "KinematicsResult",
    "MarkerMap",
    "Muscle",
    "MuscleParameters",
    "MyochainError",
    "PaperResult",
    "ParameterError",
    "PiecewiseMuscle",
    "Recording",
    "RecordingError",
    "SignalNameError",
    "SimulationResult",
    "StepSignal",
    "TimeGridError",
    "Verification",
    "Violation",
    "active_component",
    "check_admissible",
    "clamped_system",
    "discretize",
    "estimate_kinematics",
    "figure_c",
    "figure_c_inputs",
    "greybox_identify",
    "invert",
    "paper_identify",
    "passive_component",
    "process_many",
    "read_any",
    "read_c3d",
    "read_json",
    "read_recording",
    "read_trc",
    "segment_recording",
    "sigma",
    "simulate",
    "simulate_protocol",
    "stepwise_protocol",
    "verify",
    "write_csv",
    "write_json",
]
