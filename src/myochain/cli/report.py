"""``myochain report``: the pipeline on a recording, written as one HTML page."""

from __future__ import annotations

import argparse
import sys

from ._params import add_params_option, load_params
from ._recording import add_recording_arguments
from .smooth import MODEL_CHOICES

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "print_summary"]

HELP = "run the pipeline on a recording and write report.html"
DESCRIPTION = (
    "Read a recording (CSV, TRC or C3D), smooth its markers, identify stiffness and "
    "damping (unless --params is given), recover the internal forces and verify the model "
    "driven by them against the recording; write DIR/report.html with its figures, the "
    "recording as read (recording.csv), the parameters used (params.json) and, for every "
    "number, the command that reproduces it."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    add_recording_arguments(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--masses",
        metavar="M0,M1,M2,M3,M4",
        help="the five masses in kg: K and L are identified from the recording",
    )
    add_params_option(group, default=False)
    p.add_argument(
        "--kinematics-model",
        choices=MODEL_CHOICES,
        default="white-jerk",
        help="process model of the marker smoother (default white-jerk, the one invert and "
        "verify use on markers without derivatives; select: chosen for the record by "
        "held-out prediction, smooth's default; see myochain smooth --help)",
    )


def print_summary(report: object) -> None:
    """One line per section and every warning, then where the report is (stdout).

    Parameters
    ----------
    report : ReportResult
        What :func:`myochain.report.run_report` returned.
    """
    for s in report.sections:
        print(f"{s.title}: {s.headline}")
    for w in report.warnings:
        print(f"warning: {w}")
    print(f"\nreport: {report.html_path}")


def run(args: argparse.Namespace) -> int:
    from ..errors import MappingError
    from ..report.pipeline import REPORT_STEPS, run_report
    from ._console import Progress, _is_terminal, say
    from ._recording import check_options_apply, fix_hint, input_mapping
    from .identify import _masses

    masses = None if args.masses is None else _masses(args.masses)
    params = None if args.params is None else load_params(args.params)
    mapping = input_mapping(args)
    check_options_apply(args, args.recording)
    stages = len(REPORT_STEPS) - (params is not None)
    with Progress("report", stages, quiet=args.quiet) as progress:
        try:
            report = run_report(
                args.recording,
                args.out,
                params=params,
                masses=masses,
                mapping=mapping,
                kinematics_model=args.kinematics_model,
                verbose=not args.quiet and not _is_terminal(sys.stderr),
                progress=progress,
                on_warning=lambda line: say(f"myochain report: warning: {line}"),
            )
        except MappingError as exc:
            hint = fix_hint(exc, args.recording, args.mapping)
            raise MappingError(f"{exc}; {hint}", field=exc.field) from None
    print_summary(report)
    return 0
