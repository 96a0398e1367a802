"""``myochain smooth``: velocities and accelerations of the markers of a recording."""

from __future__ import annotations

import argparse

from ._console import Progress
from ._files import check_figure_path, save_plot
from ._params import positive_float
from ._recording import add_recording_arguments, read_input

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

#: Process models of the kinematics estimator: the stationary ones, "adaptive", "auto"
#: (the stationary ones averaged by likelihood) and "select" (all weighed by prediction).
MODEL_CHOICES = ("white-jerk", "constant-acceleration", "white-snap", "adaptive", "auto", "select")


HELP = "Kalman-RTS positions, velocities and accelerations of markers (x0..x4 or any)"
DESCRIPTION = (
    "Smooth the markers of a recording (CSV: t in s, markers in m, empty cell or nan = "
    "missing sample; or C3D, TRC with a marker mapping) with a Kalman filter and RTS "
    "smoother per marker, noise levels by maximum likelihood unless given. The markers "
    "are x0..x4 when the recording has them all; else every column x<k> it has; else "
    "every column but t (a record of one displacement, say). Writes every column of "
    "the recording unchanged (so that invert, identify and verify read the output as "
    "they read the input; t as read: time stamps printed rounded become the uniform "
    "grid they round, and the summary and sidecar say so) and adds, per marker, the "
    "smoothed position (xs0..xs4; xs_<m> for a marker m of another name), the velocity "
    "(v0..v4; v_<m>), the acceleration (a0..a4; a_<m>) and the standard deviation "
    "sd_<name> of each (SI); the sd_ columns mark v and a as estimates."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    add_recording_arguments(p)
    p.add_argument("--out", required=True, metavar="KINEMATICS.CSV", help="output CSV")
    p.add_argument("--plot", metavar="FIG.PNG", help="also save a figure")
    p.add_argument(
        "--model",
        choices=MODEL_CHOICES,
        default=None,
        help="process model (default select, or white-jerk when --intensity is given: "
        "select judges the stationary models and the adaptive one by how well each "
        "predicts every other sample from the rest, keeps the adaptive one unless a "
        "stationary one predicts better by more than 2 standard errors, and prints the "
        "choice; adaptive: white-snap with an intensity fitted for every sampling "
        "interval, for impacts and bursts; white-jerk, constant-acceleration, white-snap: "
        "one intensity for the record, the fastest; auto: the three stationary models "
        "averaged with their likelihood weights)",
    )
    p.add_argument(
        "--noise-sd",
        dest="noise_sd",
        type=positive_float,
        metavar="M",
        help="marker noise standard deviation in m (default: maximum likelihood)",
    )
    p.add_argument(
        "--intensity",
        type=positive_float,
        metavar="Q",
        help="process intensity, m^2/s^5 (m^2/s^7 for white-snap) of a stationary model "
        "(default: maximum likelihood)",
    )


def run(args: argparse.Namespace) -> int:
    check_figure_path(args.plot)
    from ..io import write_csv
    from ..io.kinematic_columns import kinematic_units, smoothed_recording
    from ..io.readers import recording_format
    from ..kinematics import estimate_kinematics
    from ..signals import POSITIONS

    # An intensity belongs to one stationary model: given alone, it is white jerk's.
    model = args.model or ("white-jerk" if args.intensity is not None else "select")
    with Progress("smooth", 3, quiet=args.quiet) as progress:
        progress.stage(f"reading {args.recording}")
        # A TRC or C3D file's markers become x0..x4 by its mapping; a CSV file's are its columns.
        csv = recording_format(args.recording) == "CSV"
        rec = read_input(args, require=() if csv else POSITIONS)
        progress.stage(f"smoothing the markers ({model})")
        # The recording alone: its markers x0..x4, else its x<k>, else its other columns.
        res = estimate_kinematics(
            rec,
            model=model,
            noise_sd=args.noise_sd,
            intensity=args.intensity,
        )
        progress.stage(f"writing {args.out}")
        out = smoothed_recording(
            rec, res, {"myochain": "smooth", "source": args.recording, **res.metadata()}
        )
        write_csv(
            args.out,
            {"t": out.t, **out.columns},
            metadata=out.metadata,
            units=kinematic_units(res.names),
        )
    print(res.summary())  # with model="select", its second line is what was chosen and why
    print(f"wrote {args.out}: {out.t.size} samples x {len(out.columns) + 1} columns")
    if args.plot:
        save_plot(res, args.plot)
    return 0
