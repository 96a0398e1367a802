"""``myochain simulate``: forward dynamics of the muscle to CSV, with optional marker noise."""

from __future__ import annotations

import argparse

from ..errors import ParameterError
from ._console import Progress
from ._files import check_figure_path, ensure_parent, save_plot
from ._params import add_params_option, load_params, positive_float

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "MAX_SAMPLES", "PRESETS"]

#: Longest record the command simulates (samples): beyond it the CSV alone would need
#: tens of GB, so the command refuses before allocating anything.
MAX_SAMPLES = 50_000_000

#: The input scenarios: name -> (what it is, default sampling interval in s).
PRESETS: dict[str, tuple[str, float]] = {
    "figure-c": ("the paper's figure C (0.5 s of external and internal forces)", 1e-5),
    "stepwise": (
        "the identification protocol: P_ext held at 0, then at each of --levels in "
        "increasing order (lengthening), then back down (shortening), then at 0, each for "
        "--step-duration",
        1e-3,
    ),
}
#: Load levels (N) and step duration (s) of the stepwise preset by default.
STEPWISE_LEVELS = "5,10,15,20,25,30"
STEPWISE_DURATION = 1.0
#: End time of figure C, s.
FIGURE_C_END = 0.5


HELP = "simulate the muscle and write every input and output to CSV"
DESCRIPTION = (
    "Simulate the muscle exactly (zero- or first-order hold) and write a CSV "
    "with a t column (s) and one column per named input and output (SI). With "
    "--noise-sd the file is a marker recording instead: x0..x4 carry white Gaussian "
    "noise, and every noise-free output is kept as true_<name>. Presets: "
    + "; ".join(f"{k}: {v[0]} (default --dt {v[1]:g})" for k, v in PRESETS.items())
    + "."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    p.add_argument("--preset", choices=tuple(PRESETS), help="input scenario")
    p.add_argument(
        "--inputs",
        metavar="INPUTS.CSV",
        help="CSV with t and input columns (N); "
        "overrides the preset's inputs it names, resampled linearly on the grid",
    )
    p.add_argument(
        "--dt",
        type=positive_float,
        default=None,
        help="sampling interval in s, 1/rate (default: the preset's; 1e-5 without one)",
    )
    p.add_argument(
        "--t-end",
        type=positive_float,
        default=None,
        help=f"end time in s (default {FIGURE_C_END} for figure-c, the protocol's end for "
        "stepwise, else the inputs' end)",
    )
    p.add_argument(
        "--levels",
        default=STEPWISE_LEVELS,
        metavar="N1,N2,...",
        help=f"stepwise: increasing load levels in N (default {STEPWISE_LEVELS})",
    )
    p.add_argument(
        "--step-duration",
        type=positive_float,
        default=STEPWISE_DURATION,
        metavar="S",
        help=f"stepwise: time each load is held, s (default {STEPWISE_DURATION:g})",
    )
    p.add_argument("--hold", choices=("zoh", "foh"), default="zoh", help="input hold (default zoh)")
    p.add_argument(
        "--noise-sd",
        type=float,
        default=0.0,
        metavar="M",
        help="standard deviation of white marker noise added to x0..x4, m (default 0: "
        "noise-free; 2e-5 is typical of motion capture)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="N",
        help="seed of the noise (default: a fresh one, written to the sidecar)",
    )
    add_params_option(p)
    p.add_argument("--out", required=True, metavar="SIM.CSV", help="output CSV")
    p.add_argument("--plot", metavar="FIG.PNG", help="also save a figure-C style plot")


def _levels(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(
            f"--levels must be load levels in N separated by commas, got {text!r}"
        ) from None


def _interpolated_inputs(path: str) -> tuple[dict[str, object], float]:
    """The input columns of ``path`` as functions of t (linear), and the file's end time."""
    import numpy as np

    from ..io import read_recording
    from ..signals import INPUTS
    from ..simulation import INPUT_ALIASES

    rec = read_recording(path)
    names = [c for c in rec.columns if c in INPUTS or c in INPUT_ALIASES]
    if not names:
        raise ParameterError(
            f"{path}: no input columns; expected some of {list(INPUTS)} or {list(INPUT_ALIASES)}"
        )
    if rec.t.size >= 2 and np.any(np.diff(rec.t) <= 0):
        k = int(np.argmax(np.diff(rec.t) <= 0)) + 1
        raise ParameterError(
            f"{path}: column 't' must be strictly increasing; data row {k + 1} "
            f"(t = {float(rec.t[k]):.9g} s) follows t = {float(rec.t[k - 1]):.9g} s"
        )
    out: dict[str, object] = {}
    for name in names:
        values = rec[name]
        if np.isnan(values).any():
            raise ParameterError(f"{path}: column {name!r} has missing values")

        def interp(t: np.ndarray, tt: np.ndarray = rec.t, v: np.ndarray = values) -> np.ndarray:
            return np.interp(t, tt, v)

        out[name] = interp
    return out, float(rec.t[-1])


def run(args: argparse.Namespace) -> int:
    if args.preset is None and args.inputs is None:
        raise ParameterError("give --preset or --inputs (or both)")
    if not (args.noise_sd >= 0 and args.noise_sd < float("inf")):
        raise ParameterError(f"--noise-sd must be a finite number >= 0 (m), got {args.noise_sd}")
    if args.preset == "stepwise" and args.t_end is not None:
        raise ParameterError(
            "--t-end does not apply to --preset stepwise: the protocol's length follows from "
            "--levels and --step-duration"
        )
    check_figure_path(args.plot)
    import numpy as np

    from ..model import Muscle
    from ..simulation import INPUT_ALIASES, simulate

    dt = args.dt if args.dt is not None else PRESETS.get(args.preset, ("", 1e-5))[1]
    meta: dict[str, object] = {"myochain": "simulate", "preset": args.preset}
    inputs: dict[str, object] = {}
    t_end = args.t_end
    if args.preset == "figure-c":
        from ..inputs import figure_c_inputs

        inputs = dict(figure_c_inputs())
        t_end = FIGURE_C_END if t_end is None else t_end
    elif args.preset == "stepwise":
        from ..identification.protocol import stepwise_protocol

        rate = 1.0 / dt
        levels = _levels(args.levels)
        protocol = stepwise_protocol(levels, step_duration=args.step_duration, rate=rate)
        inputs = {"P_ext": protocol.P_ext}
        t_end = float(protocol.t[-1])
        meta.update({"levels_N": levels, "step_duration_s": args.step_duration})
    if args.inputs is not None:
        given, end = _interpolated_inputs(args.inputs)
        for name in given:
            for full in INPUT_ALIASES.get(name, ()):
                inputs.pop(full, None)
        inputs.update(given)
        if t_end is None:
            t_end = end
    n = round(t_end / dt)
    if n < 1:
        raise ParameterError(f"--t-end ({t_end} s) must exceed --dt ({dt} s)")
    if n + 1 > MAX_SAMPLES:
        raise ParameterError(
            f"--t-end / --dt asks for {n + 1:.3g} samples, more than the {MAX_SAMPLES:.3g} "
            "this command writes; use a larger --dt or a shorter --t-end"
        )
    t = np.arange(n + 1) * dt
    if args.preset == "stepwise" and protocol.P_ext.size != t.size:
        raise ParameterError(  # cannot happen: stepwise_protocol builds the same grid
            f"the protocol has {protocol.P_ext.size} samples, the grid {t.size}"
        )
    from ..io import write_csv

    with Progress("simulate", 2, quiet=args.quiet) as progress:
        progress.stage(f"{t.size} samples")
        params = load_params(args.params)
        result = simulate(Muscle(params), t, inputs, hold=args.hold)
        table = dict(result.to_pandas())
        meta.update({"dt_s": dt, "hold": args.hold, "K": params.K, "L": params.L, "m": params.m})
        if args.noise_sd > 0:
            seed = args.seed if args.seed is not None else int(np.random.SeedSequence().entropy)
            table = _with_noise(table, result.names, args.noise_sd, seed)
            meta.update({"noise_sd_m": args.noise_sd, "seed": seed})
        progress.stage(f"writing {args.out}")
        ensure_parent(args.out)
        write_csv(args.out, table, metadata=meta)
    print(f"wrote {args.out}: {t.size} samples x {len(table)} columns")
    if args.plot:
        save_plot(result, args.plot)
    return 0


def _with_noise(
    table: dict[str, object], names: object, noise_sd: float, seed: int
) -> dict[str, object]:
    """A marker recording: t, the inputs, noisy x0..x4, the noise-free outputs as true_*."""
    import numpy as np

    from ..signals import INPUTS, OUTPUTS, POSITIONS

    rng = np.random.default_rng(seed)
    out: dict[str, object] = {"t": table["t"]}
    out.update({n: table[n] for n in table if n in INPUTS})
    for n in POSITIONS:
        x = np.asarray(table[n], dtype=float)
        out[n] = x + rng.normal(0.0, noise_sd, x.size)
    out.update({f"true_{n}": table[n] for n in table if n in OUTPUTS})
    return out
