"""``myochain report``: the pipeline on a recording, written as one HTML page."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import ParameterError
from ._common import add_params_option, load_params

__all__ = ["register", "run", "load_marker_map", "print_summary"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="run the pipeline on a recording and write report.html",
        description="Read a recording (CSV, TRC or C3D), smooth its markers, identify "
        "stiffness and damping (unless --params is given), recover the internal forces and "
        "verify the model driven by them against the recording; write DIR/report.html with "
        "its figures, the recording as read (recording.csv), the parameters used "
        "(params.json) and, for every number, the command that reproduces it.",
    )
    p.add_argument("recording", metavar="RECORDING", help="recording file: .csv, .trc or .c3d")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--masses",
        metavar="M0,M1,M2,M3,M4",
        help="the five masses in kg: K and L are identified from the recording",
    )
    add_params_option(group)
    p.add_argument(
        "--marker-map",
        metavar="FILE",
        help='TRC/C3D: JSON naming the markers, {"x0": "LABEL", ..., "x4": "LABEL", '
        '"origin": "LABEL", "axis": [ax, ay, az]}; for C3D also "analog": {"P_ext": '
        '"CHANNEL", "emg1": "CHANNEL"}',
    )
    p.add_argument(
        "--kinematics-model",
        choices=("white-jerk", "constant-acceleration", "white-snap", "auto"),
        default="white-jerk",
        help="process model of the marker smoother (default white-jerk; auto: the three "
        "weighed by their likelihood)",
    )
    p.set_defaults(func=run)


def load_marker_map(path: str | None) -> tuple[object, dict[str, str] | None]:
    """The marker map and analog mapping of ``--marker-map FILE`` (or ``(None, None)``)."""
    if path is None:
        return None, None
    from ..io.projection import MarkerMap

    with open(path, encoding="utf-8") as fh:
        try:
            data = json.load(fh)
        except ValueError as exc:
            raise ParameterError(f"--marker-map {path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ParameterError(
            f"--marker-map {path}: expected a JSON object, got {type(data).__name__}"
        )
    analog = data.pop("analog", None)
    if analog is not None and not (
        isinstance(analog, dict) and all(isinstance(v, str) for v in analog.values())
    ):
        raise ParameterError(f'--marker-map {path}: "analog" must map columns to channel labels')
    if "axis" in data and isinstance(data["axis"], list):
        data["axis"] = tuple(data["axis"])
    return MarkerMap.from_mapping(data), analog


def print_summary(report: object) -> None:
    """One line per section and every warning, then where the report is (stdout)."""
    for s in report.sections:
        print(f"{s.title}: {s.headline}")
    for w in report.warnings:
        print(f"warning: {w}")
    print(f"\nreport: {report.html_path}")


def run(args: argparse.Namespace) -> int:
    from ..report.pipeline import REPORT_STEPS, run_report
    from ._console import Progress, _is_terminal, say
    from .identify import _masses

    masses = None if args.masses is None else _masses(args.masses)
    params = None if args.params is None else load_params(args.params)
    marker_map, analog = load_marker_map(args.marker_map)
    stages = len(REPORT_STEPS) - (params is not None)
    with Progress("report", stages, quiet=args.quiet) as progress:
        report = run_report(
            args.recording,
            args.out,
            params=params,
            masses=masses,
            marker_map=marker_map,
            analog=analog,
            kinematics_model=args.kinematics_model,
            verbose=not args.quiet and not _is_terminal(sys.stderr),
            progress=progress,
            on_warning=lambda line: say(f"myochain report: warning: {line}"),
        )
    print_summary(report)
    return 0
