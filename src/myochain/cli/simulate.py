"""``myochain simulate``: forward dynamics of the muscle to CSV."""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import ParameterError
from ..inputs import FIGURE_C_T_END, figure_c_inputs
from ..io import read_recording, write_csv
from ..model import Muscle
from ..presets import PRESETS
from ..signals import INPUTS
from ..simulation import INPUT_ALIASES, simulate
from ._common import add_params_option, ensure_parent, load_params, positive_float, save_plot

__all__ = ["register", "run", "MAX_SAMPLES"]

#: Longest record the command simulates (samples): beyond it the CSV alone would need
#: tens of GB, so the command refuses before allocating anything.
MAX_SAMPLES = 50_000_000


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate the muscle and write every input and output to CSV",
        description="Simulate the muscle exactly (zero- or first-order hold) and write a CSV "
        "with a t column (s) and one column per named input and output (SI).",
    )
    p.add_argument(
        "--preset", choices=PRESETS, help="input scenario (figure-c: the paper's figure C)"
    )
    p.add_argument(
        "--inputs",
        metavar="INPUTS.CSV",
        help="CSV with t and input columns (N); "
        "overrides the preset's inputs it names, resampled linearly on the grid",
    )
    p.add_argument(
        "--dt", type=positive_float, default=1e-5, help="sampling interval in s (default 1e-5)"
    )
    p.add_argument(
        "--t-end",
        type=positive_float,
        default=None,
        help=f"end time in s (default {FIGURE_C_T_END} for the preset, else the inputs' end)",
    )
    p.add_argument("--hold", choices=("zoh", "foh"), default="zoh", help="input hold (default zoh)")
    add_params_option(p)
    p.add_argument("--out", required=True, metavar="SIM.CSV", help="output CSV")
    p.add_argument("--plot", metavar="FIG.PNG", help="also save a figure-C style plot")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.preset is None and args.inputs is None:
        raise ParameterError("give --preset or --inputs (or both)")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure

        ext = args.plot.rpartition(".")[2].lower() if "." in args.plot else ""
        formats = Figure().canvas.get_supported_filetypes()
        if ext not in formats:
            raise ParameterError(
                f"--plot {args.plot!r}: unknown figure format {ext!r}; use one of {sorted(formats)}"
            )
    inputs: dict[str, object] = dict(figure_c_inputs()) if args.preset == "figure-c" else {}
    t_end = args.t_end
    if args.inputs is not None:
        rec = read_recording(args.inputs)
        names = [c for c in rec.columns if c in INPUTS or c in INPUT_ALIASES]
        if not names:
            raise ParameterError(
                f"{args.inputs}: no input columns; expected some of {list(INPUTS)} or {list(INPUT_ALIASES)}"
            )
        if rec.t.size >= 2 and np.any(np.diff(rec.t) <= 0):
            k = int(np.argmax(np.diff(rec.t) <= 0)) + 1
            raise ParameterError(
                f"{args.inputs}: column 't' must be strictly increasing; data row {k + 1} "
                f"(t = {float(rec.t[k])!r} s) follows t = {float(rec.t[k - 1])!r} s"
            )
        for name in names:
            values = rec[name]
            if np.isnan(values).any():
                raise ParameterError(f"{args.inputs}: column {name!r} has missing values")
            tt = rec.t

            def interp(t: np.ndarray, tt: np.ndarray = tt, v: np.ndarray = values) -> np.ndarray:
                return np.interp(t, tt, v)

            for full in INPUT_ALIASES.get(name, ()):
                inputs.pop(full, None)
            inputs[name] = interp
        if t_end is None and args.preset is None:
            t_end = float(rec.t[-1])
    if t_end is None:
        t_end = FIGURE_C_T_END
    n = round(t_end / args.dt)
    if n < 1:
        raise ParameterError(f"--t-end ({t_end} s) must exceed --dt ({args.dt} s)")
    if n + 1 > MAX_SAMPLES:
        raise ParameterError(
            f"--t-end / --dt asks for {n + 1:.3g} samples, more than the {MAX_SAMPLES:.3g} "
            "this command writes; use a larger --dt or a shorter --t-end"
        )
    t = np.arange(n + 1) * args.dt
    result = simulate(Muscle(load_params(args.params)), t, inputs, hold=args.hold)
    ensure_parent(args.out)
    write_csv(args.out, result.to_pandas(), metadata={"myochain": "simulate", "units": "SI"})
    print(f"wrote {args.out}: {t.size} samples x {len(result.names) + 1} columns")
    if args.plot:
        save_plot(result, args.plot)
    return 0
