"""myochain: a skeletal muscle as a linear state-space system.

Wojnicz & Wittbrodt's five-part rheological muscle (two tendons, three active belly
parts) built as a named :class:`control.StateSpace`, simulated exactly, analysed as a
control engineer would, identified from marker recordings, and inverted for the internal
forces of its parts.
"""

from .admissible import AdmissibilityReport, Bounds, Violation, check_admissible
from .discretize import Discretization, discretize
from .errors import (
    IdentificationError,
    MyochainError,
    ParameterError,
    RecordingError,
    SignalNameError,
    TimeGridError,
)
from .inputs import StepSignal, figure_c_inputs, sigma
from .io import Recording, read_recording, write_csv
from .model import Muscle
from .parameters import MuscleParameters
from .presets import figure_c
from .simulate import SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "AdmissibilityReport",
    "Bounds",
    "Discretization",
    "IdentificationError",
    "Muscle",
    "MuscleParameters",
    "MyochainError",
    "ParameterError",
    "Recording",
    "RecordingError",
    "SignalNameError",
    "SimulationResult",
    "StepSignal",
    "TimeGridError",
    "Violation",
    "check_admissible",
    "discretize",
    "figure_c",
    "figure_c_inputs",
    "read_recording",
    "sigma",
    "simulate",
    "write_csv",
]
