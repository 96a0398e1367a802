"""``myochain analyze``: poles, modes, static gains, Bode plot and the kernels of eqs. 8-9."""

from __future__ import annotations

import argparse
import json

from ._console import Progress
from ._files import check_figure_path, ensure_parent, save_plot
from ._params import add_params_option, load_params

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


HELP = "modes, static gains, Bode plot and convolution kernels of the muscle"
DESCRIPTION = (
    "Analyse the muscle as a linear system: poles, natural frequencies and "
    "damping ratios, DC gains of output:input pairs, a Bode plot, and the kernels "
    "A0, A1, A2, s_i, B_i, D_ij of eqs. 8-9. SI units."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    add_params_option(p)
    p.add_argument(
        "--pairs",
        metavar="OUT:IN,...",
        default=None,
        help="output:input pairs, e.g. x0:P_ext,x4:P11 (default: a set of five)",
    )
    p.add_argument("--json", metavar="OUT.JSON", help="write poles, modes, dc_gain and kernels")
    p.add_argument("--bode", metavar="FIG.PNG", help="save a Bode plot of the pairs")


def run(args: argparse.Namespace) -> int:
    check_figure_path(args.bode, "--bode")
    from ..analysis import ConvolutionKernels, dc_gain, frequency_response, modes, parse_pairs
    from ..analysis.summary import analysis_summary
    from ..io.atomic import atomic_write_text
    from ..model import Muscle

    with Progress("analyze", 2, quiet=args.quiet) as progress:
        progress.stage("modes and gains")
        muscle = Muscle(load_params(args.params))
        pairs = parse_pairs(args.pairs)
        mode_table = modes(muscle)
        gains = dc_gain(muscle, pairs).as_dict()
        progress.stage("kernels of eqs. 8-9")
        kernels = ConvolutionKernels.from_muscle(muscle)
    print("Modes")
    print(mode_table)
    print("\nDC gains")
    for label, g in gains.items():
        unit = next(p.unit for p in pairs if p.label == label)
        print(f"  {label:>16} = {g:+.6g} {unit}")
    print()
    print(kernels.table())
    if args.json:
        ensure_parent(args.json)
        summary = analysis_summary(muscle, pairs, kernels)
        atomic_write_text(args.json, json.dumps(summary, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    if args.bode:
        save_plot(frequency_response(muscle, pairs), args.bode, option="--bode")
    return 0
