"""``myochain invert``: internal forces from a recording (eqs. 5, 7, joint estimation)."""

from __future__ import annotations

import argparse

from ._console import Progress
from ._files import check_figure_path, save_plot
from ._params import add_params_option, load_params, positive_float
from ._recording import add_recording_arguments, read_input

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "muscle_for"]


HELP = "recover the internal forces of the parts from a recording"
DESCRIPTION = (
    "Recover the nodal forces f1..f4 and the element forces of the balanced "
    "(eq. 5), unbalanced (eq. 7) or joint Kalman-smoother model from a recording "
    "(CSV: t, x0..x4 in m, P_ext in N; optional v0..v4, a0..a4, emg1..emg3; or C3D, "
    "TRC). Derivative "
    "columns without sd_ columns are taken as exact (a simulation); with them (the "
    "output of 'myochain smooth') as estimates with their uncertainty. Writes t, f1..f4, "
    "the element forces and sd_ columns where known (N); the file's JSON sidecar keeps the "
    "notes, the warnings, why the model was chosen and, for the joint model, the prior "
    "(and the weights of the priors averaged), the hold of P_ext and the detected steps "
    "(time, its sd, what stepped, each nodal force's step and its sd)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    add_recording_arguments(p)
    add_params_option(p)
    p.add_argument("--out", required=True, metavar="FORCES.CSV", help="output CSV")
    p.add_argument(
        "--model",
        choices=("auto", "balanced", "unbalanced", "joint"),
        default="auto",
        help="balanced (eq. 5), unbalanced (eq. 7) or joint (Kalman smoother of the "
        "force-augmented muscle). The algebraic models are exact with exact derivatives "
        "(v0..v4, a0..a4 of a simulation) and amplify the errors of estimated ones (of "
        "'myochain smooth'); default auto: balanced when the recording has exact "
        "v0..v4 and a0..a4, joint otherwise (markers alone, or smoothed derivatives)",
    )
    p.add_argument(
        "--closure",
        choices=("least-imbalance", "emg"),
        default=None,
        help="how P2 is fixed (unbalanced, joint); default emg if an emg2 column exists",
    )
    p.add_argument(
        "--noise-sd",
        type=positive_float,
        default=None,
        metavar="M",
        help="marker noise sd in m (default: estimated)",
    )
    p.add_argument(
        "--span", type=positive_float, default=0.1, help="balance-test span in s (default 0.1)"
    )
    p.add_argument(
        "--alpha", type=positive_float, default=0.01, help="significance level (default 0.01)"
    )
    p.add_argument("--plot", metavar="FIG.PNG", help="also save a plot of the forces")


def muscle_for(params: object, model: str) -> object:
    """The model for a parameter file: a work-dependent piecewise muscle when the file has
    per-step or per-work tables (algebraic models only), else the single set."""
    if model != "joint" and (params.extra.get("per_step") or params.extra.get("per_work")):
        from ..identification.piecewise import PiecewiseMuscle

        return PiecewiseMuscle.from_parameters(params)
    from ..model import Muscle

    return Muscle(params)


def run(args: argparse.Namespace) -> int:
    check_figure_path(args.plot)
    from ..forces import invert
    from ..io import write_csv

    with Progress("invert", 3, quiet=args.quiet) as progress:
        progress.stage(f"reading {args.recording}")
        params = load_params(args.params)
        rec = read_input(args, require=("x0", "x1", "x2", "x3", "x4", "P_ext"))
        model, why = _model(args.model, rec)
        progress.stage(f"{model} model")
        result = invert(
            muscle_for(params, model),
            rec,
            model,
            closure=args.closure,
            noise_sd=args.noise_sd,
            span=args.span,
            alpha=args.alpha,
        )
        progress.stage(f"writing {args.out}")
        meta: dict[str, object] = {
            "myochain": "invert",
            "source": args.recording,
            "model": model,
            "kinematics": result.kinematics,
        }
        if why:
            meta["model_reason"] = why
        if result.closure:
            meta["closure"] = result.closure
        if result.balance is not None:
            meta["balanced test p"] = float(result.balance.p_value)
        if result.initial_state is not None:  # verify starts its simulation there
            meta["initial_state"] = [float(v) for v in result.initial_state]
        if result.joint is not None:  # the prior(s), the hold and the detected steps
            meta["prior"] = result.joint.prior
            if result.joint.prior_weights:
                meta["prior_weights"] = {k: float(v) for k, v in result.joint.prior_weights.items()}
            meta["hold"] = result.joint.hold
            meta["steps"] = [
                {k: v if isinstance(v, str) else float(v) for k, v in row.items()}
                for row in result.joint.steps_frame().to_dict(orient="records")
            ]
        meta["notes"] = list(result.notes)  # (they travel with the file, as the warnings)
        meta["warnings"] = list(result.warnings)
        write_csv(args.out, result.to_pandas(), metadata=meta)
    if why:
        print(f"model: {model} ({why})")
    print(result.summary())
    print(f"wrote {args.out}: {result.t.size} samples")
    if args.plot:
        save_plot(result, args.plot)
    return 0


def _model(choice: str, rec: object) -> tuple[str, str]:
    """The model ``--model auto`` stands for on *rec*, and why (empty when chosen)."""
    if choice != "auto":
        return choice, ""
    from ..forces import auto_model

    model, why = auto_model(rec)  # type: ignore[arg-type]
    return model, f"auto: {why}"
