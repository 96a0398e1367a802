"""``myochain smooth``: velocities and accelerations of the markers of a recording."""

from __future__ import annotations

import argparse

from ..io import read_recording, write_csv
from ..kinematics import MODELS, estimate_kinematics
from ..signals import POSITIONS
from ._common import ensure_parent, positive_float, save_plot

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "smooth",
        help="Kalman-RTS positions, velocities and accelerations of the markers x0..x4",
        description="Smooth the markers x0..x4 of a recording CSV (t in s, markers in m, "
        "empty cell or nan = missing sample) with a Kalman filter and RTS smoother per "
        "marker, noise levels by maximum likelihood unless given, and write t, x0..x4, "
        "v0..v4, a0..a4 and their sd_ columns (SI) to CSV.",
    )
    p.add_argument("recording", metavar="RECORDING.CSV", help="recording CSV (DESIGN.md 7)")
    p.add_argument("--out", required=True, metavar="KINEMATICS.CSV", help="output CSV")
    p.add_argument("--plot", metavar="FIG.PNG", help="also save a figure")
    p.add_argument(
        "--model",
        choices=(*MODELS, "auto"),
        default="white-jerk",
        help="process model (default white-jerk; auto: the three averaged with their "
        "likelihood weights)",
    )
    p.add_argument(
        "--measurement-sd",
        type=positive_float,
        metavar="M",
        help="marker noise standard deviation in m (default: maximum likelihood)",
    )
    p.add_argument(
        "--intensity",
        type=positive_float,
        metavar="Q",
        help="process intensity, m^2/s^5 (m^2/s^7 for white-snap) (default: maximum likelihood)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    rec = read_recording(args.recording, require=("t", *POSITIONS))
    res = estimate_kinematics(
        rec.t,
        rec,
        model=args.model,
        noise_sd=args.measurement_sd,
        intensity=args.intensity,
    )
    ensure_parent(args.out)
    meta = {"myochain": "smooth", "units": "SI", "source": args.recording, **res.metadata()}
    write_csv(args.out, res.to_pandas(), metadata=meta)
    print(res.summary())
    print(f"wrote {args.out}: {res.t.size} samples x {len(res.to_pandas().columns)} columns")
    if args.plot:
        save_plot(res, args.plot)
    return 0
