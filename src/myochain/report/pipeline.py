"""``myochain report``: the pipeline on a user's recording, as one HTML page.

The steps (:data:`REPORT_STEPS`): the recording as read, kinematics, identification (when
no parameters are given), internal forces, verification. ``myochain demo`` runs the same
steps on the built-in figure-C recording (:mod:`myochain.demo`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import ParameterError, RecordingError
from ..signals import POSITIONS
from .context import ReportContext
from .runner import ReportResult, _Step, print_warning, run_steps, write_report

__all__ = ["run_report", "REPORT_STEPS", "report_steps"]

#: Names of the steps of a report, in order ("identification" only without parameters).
REPORT_STEPS: tuple[str, ...] = (
    "recording",
    "kinematics",
    "identification",
    "forces",
    "verification",
)


def report_steps(*, identify: bool, kinematics_model: str = "white-jerk") -> list[_Step]:
    """The steps of a report, as (name, function of the context).

    Parameters
    ----------
    identify : bool
        Include the identification of K and L.
    kinematics_model : str
        Process model of the kinematics step.

    Returns
    -------
    list of (str, callable)
    """
    from .forces_section import forces_section
    from .identification_section import identification_section
    from .kinematics_section import kinematics_section
    from .recording_section import recording_section
    from .verification_section import verification_section

    def kinematics(ctx: ReportContext) -> Any:
        return kinematics_section(ctx, kinematics_model)

    steps: list[_Step] = [("recording", recording_section), ("kinematics", kinematics)]
    if identify:
        steps.append(("identification", identification_section))
    steps += [("forces", forces_section), ("verification", verification_section)]
    return steps


def _read(path: str, mapping: Any) -> Any:
    from ..io.readers import read_any

    rec = read_any(path, mapping)
    missing = [n for n in (*POSITIONS, "P_ext") if n not in rec]
    if missing:
        hint = (
            "name the markers x0..x4 and the load channel with a mapping (--markers, "
            "--analog or --mapping FILE)"
            if not path.lower().endswith(".csv")
            else "the recording needs t, x0..x4 (m) and P_ext (N)"
        )
        raise RecordingError(f"{path}: the recording has no {missing}; {hint}")
    return rec


def run_report(
    recording: str | os.PathLike[str] | Any,
    out_dir: str,
    *,
    params: Any = None,
    masses: Sequence[float] | None = None,
    mapping: Any = None,
    kinematics_model: str = "white-jerk",
    verbose: bool = True,
    progress: Any = None,
    on_warning: Callable[[str], None] | None = None,
) -> ReportResult:
    """Run the pipeline on a recording and write ``out_dir/report.html`` with its figures.

    Parameters
    ----------
    recording : path-like, Recording, mapping or pandas.DataFrame
        A CSV, TRC or C3D file (read with :func:`myochain.io.read_any`), or a recording
        with ``t`` (s), ``x0..x4`` (m) and ``P_ext`` (N).
    out_dir : str
        Output folder (created): ``report.html``, the figures, ``recording.csv`` (the
        recording as read) and ``params.json``, which the report's commands read.
    params : MuscleParameters, optional
        The muscle; without it, K and L are identified (``masses`` required).
    masses : sequence of 5 floats, optional
        m0..m4 in kg, for the identification.
    mapping : RecordingMapping, dict or path-like, optional
        For TRC and C3D: which markers are ``x0..x4`` and which channel is ``P_ext``
        (see :func:`myochain.io.read_any`).
    kinematics_model : str
        Process model of the kinematics step (see
        :func:`~myochain.kinematics.estimate_kinematics`).
    verbose : bool
        Print the steps to standard error.
    progress : object, optional
        A progress bar with ``stage(text)``.
    on_warning : callable, optional
        Called with each warning line (default: printed on standard error when verbose).

    Returns
    -------
    ReportResult
        The sections and the path of the report; ``.warnings`` lists every warning.

    Raises
    ------
    ParameterError
        Neither ``params`` nor ``masses``.
    RecordingError
        The recording lacks ``x0..x4`` or ``P_ext``.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .. import __version__
    from ..io.recording import as_recording

    if params is None and masses is None:
        raise ParameterError(
            "give the muscle's parameters (--params P.JSON) or its masses (--masses "
            "M0,...,M4 in kg) to identify K and L"
        )
    ctx = ReportContext(
        out_dir, params, verbose=verbose, masses=params.m if masses is None else masses
    )
    is_path = isinstance(recording, (str, os.PathLike))
    source = os.fspath(recording) if is_path else "recording in memory"

    def read_recording(c: ReportContext) -> Any:
        from .recording_section import recording_section

        c.recording = _read(source, mapping) if is_path else as_recording(recording)
        os.makedirs(out_dir, exist_ok=True)  # only for a recording that can be reported on
        return recording_section(c)

    steps = report_steps(identify=params is None, kinematics_model=kinematics_model)
    steps[0] = ("recording", read_recording)
    if on_warning is None and verbose:
        on_warning = print_warning
    sections = run_steps(ctx, steps, progress=progress, on_warning=on_warning)
    facts = [
        ("recording", source),
        ("parameters", "identified here (params.json)" if params is None else "given"),
        ("myochain", __version__),
    ]
    return write_report(
        ctx,
        sections,
        title=f"myochain report: {os.path.basename(source)}",
        intro="The pipeline on this recording: the recording as read, kinematics from the "
        "markers with their uncertainty, "
        + ("identification of stiffness and damping, " if params is None else "")
        + "internal forces, and the model driven by them against the recording. The "
        "commands under each section, run in this folder, reproduce its numbers.",
        facts=facts,
    )
