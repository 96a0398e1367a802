"""``myochain demo``: the whole pipeline on the paper's model, with a report."""

from __future__ import annotations

import argparse

from ..demo import STEP_NAMES
from ._params import add_params_option, load_params

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


HELP = "run the main job on the paper's model and write a report"
DESCRIPTION = (
    "Run every capability on the built-in paper model: the figure-C simulation and the "
    "analysis of the model, then the report that 'myochain report' writes for a recording "
    "(the recording as read, kinematics, identification, internal forces, verification) "
    "on figure C sampled at 1 kHz with marker noise; print a summary and write "
    "report.html with its figures."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    p.add_argument(
        "--out",
        default="myochain-demo",
        metavar="DIR",
        help="output directory (default ./myochain-demo)",
    )
    p.add_argument(
        "--steps",
        default=None,
        metavar="A,B",
        help="comma-separated subset of steps: " + ", ".join(STEP_NAMES),
    )
    add_params_option(p)


def run(args: argparse.Namespace) -> int:
    import sys

    from ..demo import run_demo
    from ._console import Progress, _is_terminal

    steps = None if args.steps is None else [s.strip() for s in args.steps.split(",") if s.strip()]
    with Progress("demo", len(steps or STEP_NAMES), quiet=args.quiet) as progress:
        report = run_demo(
            args.out,
            params=load_params(args.params),
            steps=steps,
            verbose=not args.quiet and not _is_terminal(sys.stderr),
            progress=progress,
        )
    print(report)
    print(f"\nreport: {report.html_path}")
    return 0
