"""``myochain identify``: stiffness and damping from a stepwise-protocol recording."""

from __future__ import annotations

import argparse
import json

from ..errors import ParameterError
from ._console import Progress
from ._files import check_figure_path, ensure_parent, save_plot
from ._recording import add_recording_arguments, read_input

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


HELP = "identify K and L from a stepwise lengthening/shortening recording"
DESCRIPTION = (
    "Identify the stiffness K (N/m) and damping L (N s/m) of the five parts "
    "from a recording (CSV: t, x0..x4 in m, P_ext in N; or C3D, TRC) of stepwise lengthening and "
    "shortening, by the paper's eqs. 3-4 or by a grey-box maximum-likelihood fit to the "
    "raw markers. Writes a parameter JSON (pooled K, L, m; K_se, L_se for the grey-box "
    "method; per-step and per-work tables)."
)


#: The grey-box options whose default, ``auto``, is chosen by likelihood: the option, its
#: other values, and what it sets.
CHOSEN_BY_LIKELIHOOD = (
    ("--hold", ("zoh", "foh"), "the load between samples, constant (zoh) or linear (foh)"),
    ("--drift", ("none", "linear"), "a linear drift of each marker besides its offset"),
    (
        "--initial-state",
        ("rest", "equilibrium", "free"),
        "the muscle at the first sample: at rest, in equilibrium under the first load, or "
        "free (a recording that starts during a transient)",
    ),
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    add_recording_arguments(p)
    p.add_argument("--out", required=True, metavar="PARAMS.JSON", help="output parameter JSON")
    p.add_argument(
        "--method",
        choices=("paper", "greybox"),
        default="greybox",
        help="paper: eq. 3 at the steady states, eq. 4 in the transients; greybox: "
        "maximum-likelihood output-error fit to the raw markers (default)",
    )
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--masses", metavar="M0,M1,M2,M3,M4", help="the five masses in kg (from imaging)"
    )
    group.add_argument(
        "--params",
        metavar="BASE.JSON",
        help="parameter JSON giving the masses (and the grey-box starting values)",
    )
    p.add_argument(
        "--stiffness",
        choices=("secant", "incremental"),
        default="secant",
        help="form of eq. 3 for the paper method (default: secant, as written)",
    )
    for option, choices, what in CHOSEN_BY_LIKELIHOOD:
        p.add_argument(
            option,
            choices=("auto", *choices),
            default="auto",
            help=f"grey-box: {what}; auto chooses by likelihood (default)",
        )
    p.add_argument(
        "--steps",
        metavar="TIMES|STEPS.CSV",
        help="the load steps given by hand: onset times in s separated by commas, or a CSV "
        "with a column 'onset' (s) and optionally 'steady_begin', 'steady_end' (s), one row "
        "per step (default: found from the plateaus of P_ext)",
    )
    p.add_argument(
        "--per",
        default="none",
        metavar="WHAT",
        help="grey-box: also fit per kind of work and/or per step, comma-separated from "
        "'work', 'step', and test their consistency with each other (default none: the "
        "pooled fit only)",
    )
    p.add_argument("--report", metavar="FIG.PNG", help="save a figure of the estimates")


def _masses(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ParameterError(
            f"--masses must be 5 numbers in kg separated by commas, got {text!r}"
        ) from None
    if len(values) != 5:
        raise ParameterError(f"--masses needs 5 values m0..m4 in kg, got {len(values)}")
    return values


def _steps(text: str) -> tuple[list[float], list[tuple[float, float]] | None]:
    """Onset times (s) and optional steady windows (s) from ``--steps``."""
    from pathlib import Path

    if Path(text).is_file():
        import pandas as pd

        try:
            table = pd.read_csv(text)
        except (ValueError, OSError) as exc:
            raise ParameterError(f"--steps: cannot read {text} as CSV ({exc})") from None
        if "onset" not in table.columns:
            raise ParameterError(
                f"--steps: {text} needs a column 'onset' (s), found {list(table.columns)}"
            )
        onsets = [float(v) for v in table["onset"]]
        steady = None
        if {"steady_begin", "steady_end"} <= set(table.columns):
            steady = [
                (float(a), float(b))
                for a, b in zip(table["steady_begin"], table["steady_end"], strict=True)
            ]
        return onsets, steady
    try:
        onsets = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(
            f"--steps must be onset times in s separated by commas or a CSV file, got {text!r}"
        ) from None
    if not onsets:
        raise ParameterError("--steps needs at least one onset time in s")
    return onsets, None


def run(args: argparse.Namespace) -> int:
    check_figure_path(args.report, "--report")
    masses = None if args.masses is None else _masses(args.masses)
    from ..identification import greybox_identify, paper_identify, segment_recording
    from ..io.atomic import atomic_write_text
    from ..parameters import MuscleParameters
    from ..signals import POSITIONS

    with Progress("identify", 3, quiet=args.quiet) as progress:
        progress.stage(f"reading {args.recording}")
        rec = read_input(args, require=("P_ext", *POSITIONS))
        base = MuscleParameters.load(args.params) if args.params else None
        if base is not None:
            masses = base.m
        segmentation = None
        if args.steps is not None:
            onsets, steady = _steps(args.steps)
            segmentation = segment_recording(rec, steps=onsets, steady=steady)
        if args.method == "paper":
            progress.stage("eqs. 3-4 per step")
            result = paper_identify(
                rec, masses, stiffness=args.stiffness, segmentation=segmentation
            )
        else:
            per = (
                []
                if args.per.strip() == "none"
                else [s.strip() for s in args.per.split(",") if s.strip()]
            )
            fits = ", ".join(["pooled", *(f"per {w}" for w in per)])
            progress.stage(f"grey-box fit ({fits})")
            result = greybox_identify(
                rec,
                masses,
                start=base or "auto",
                segmentation=segmentation,
                per=per,
                hold=args.hold,
                drift=args.drift,
                initial_state=args.initial_state,
            )
        progress.stage(f"writing {args.out}")
        data = result.to_dict()
        data["recording"] = args.recording
        ensure_parent(args.out)
        atomic_write_text(args.out, json.dumps(data, indent=2, allow_nan=False) + "\n")
        MuscleParameters.load(args.out)  # the file must load as parameters
    n_steps = 0 if result.segmentation is None else len(result.segmentation.steps)
    line = f"method: {args.method}; {n_steps} steps"
    verdict = data.get("diagnostics", {}).get("verdict")
    if verdict is not None:
        line += f"; diagnostics: {verdict}"
    print(line)
    se = data.get("K_se"), data.get("L_se")
    for k in range(5):
        line = f"  part {k}: K = {result.params.K[k]:.6g} N/m, L = {result.params.L[k]:.6g} N s/m"
        if se[0] is not None:
            line += f"  (se {se[0][k]:.3g}, {se[1][k]:.3g})"
        print(line)
    print(f"wrote {args.out}")
    if args.report:
        save_plot(result, args.report, dpi=110, option="--report")
    return 0
