"""``myochain verify``: the model with estimated forces against the recording (section 5)."""

from __future__ import annotations

import argparse

from ..errors import RecordingError
from ._console import Progress
from ._files import check_figure_path, save_plot
from ._params import add_params_option, load_params, positive_float
from ._recording import add_recording_arguments, read_input

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


HELP = "simulate with estimated forces and compare with the recording and EMG"
DESCRIPTION = (
    "Simulate the muscle with the recorded P_ext and the forces of FORCES.CSV "
    "(columns t, f1..f4 in N, e.g. from 'myochain invert') and compare markers, "
    "velocities, accelerations and the tendon forces of eqs. 10-11 with the recording "
    "(RMSE, NRMSE = RMSE / range of the reference between its 1st and 99th percentiles, "
    "R^2); compare each part's force with "
    "its EMG envelope (correlation and lag) where emg1..emg3 exist."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    add_recording_arguments(p)
    add_params_option(p)
    p.add_argument("--forces", required=True, metavar="FORCES.CSV", help="estimated forces")
    p.add_argument("--json", metavar="OUT.JSON", help="also write the figures as JSON")
    p.add_argument(
        "--max-lag", type=positive_float, default=0.2, help="largest EMG lag in s (default 0.2)"
    )
    p.add_argument("--plot", metavar="FIG.PNG", help="also save simulated vs recorded signals")


def run(args: argparse.Namespace) -> int:
    check_figure_path(args.plot)
    import numpy as np

    from ..forces import verify
    from ..io import read_recording
    from ..model import Muscle

    with Progress("verify", 2, quiet=args.quiet) as progress:
        progress.stage("reading")
        muscle = Muscle(load_params(args.params))
        rec = read_input(args, require=("x0", "x1", "x2", "x3", "x4", "P_ext"))
        forces = read_recording(args.forces, require=("f1", "f2", "f3", "f4"))
        if forces.t.shape != rec.t.shape or not np.allclose(forces.t, rec.t, rtol=0, atol=1e-9):
            raise RecordingError(
                f"{args.forces}: time column does not match {args.recording} "
                f"({forces.t.size} vs {rec.t.size} samples)"
            )
        progress.stage("simulating with the forces")
        result = verify(muscle, rec, forces, max_lag=args.max_lag)
    print(result)
    from ..forces.quality import parameter_quality

    quality = parameter_quality(muscle)
    if quality.verdict not in (None, "ok"):
        print(f"warning: {quality.warning()}")
    elif quality.has_errors:
        print(
            f"parameters: standard errors known ({quality.source}); invert with this file "
            "propagates them into the force sd"
        )
    if args.json:
        result.to_json(args.json)
        print(f"wrote {args.json}")
    if args.plot:
        save_plot(result, args.plot)
    return 0
