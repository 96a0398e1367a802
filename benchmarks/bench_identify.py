"""Runtime and accuracy of the two identification methods on the acceptance protocol.

Protocol: the paper's muscle, 6 load levels of 5 N up and back down, 1 s per step, 1 kHz,
marker noise 0.02 mm (seeded). Prints, per method, the largest relative errors of K and L
against the true parameters, the coverage of the grey-box standard errors, and runtimes.

Run: ``python benchmarks/bench_identify.py [--seeds 5]``
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from myochain import Muscle, MuscleParameters
from myochain.identification import (
    IdentificationWarning,
    greybox_identify,
    paper_identify,
    simulate_protocol,
    stepwise_protocol,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="number of noise realisations")
    args = ap.parse_args()
    truth = MuscleParameters.paper()
    muscle = Muscle(truth)
    protocol = stepwise_protocol()

    # Paper's method on settled noise-free data with exact derivatives (2 s steps).
    clean = simulate_protocol(
        muscle, stepwise_protocol(step_duration=2.0), noise_sd=0.0, derivatives=True
    )
    t0 = time.perf_counter()
    res = paper_identify(clean, truth.m)
    dt_clean = time.perf_counter() - t0
    print(
        f"paper, noise-free settled, exact derivatives: max |dK/K| = "
        f"{np.max(np.abs(res.params.K / truth.K - 1)):.2e}, max |dL/L| = "
        f"{np.max(np.abs(res.params.L / truth.L - 1)):.2e}  ({dt_clean:.2f} s)"
    )
    print()
    header = f"{'seed':>4} {'method':<24} {'max dK/K %':>10} {'max dL/L %':>10} {'in 3 SE':>8} {'time s':>7}"
    print(header)
    for seed in range(args.seeds):
        rec = simulate_protocol(muscle, protocol, noise_sd=2e-5, rng=seed)
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentificationWarning)
            paper = paper_identify(rec, truth.m)
        t_paper = time.perf_counter() - t0
        t0 = time.perf_counter()
        grey = greybox_identify(rec, truth.m, start=paper.params)
        t_grey = time.perf_counter() - t0
        t0 = time.perf_counter()
        quick = greybox_identify(rec, truth.m, start="quick")
        t_quick = time.perf_counter() - t0
        for name, r, tt, se in (
            ("paper (smoothed deriv.)", paper, t_paper, False),
            ("grey-box from paper", grey, t_grey, True),
            ("grey-box, quick start", quick, t_quick, True),
        ):
            eK = 100 * np.max(np.abs(r.params.K / truth.K - 1))
            eL = 100 * np.max(np.abs(r.params.L / truth.L - 1))
            cover = "-"
            if se:
                z = np.abs(
                    np.concatenate(
                        [(r.params.K - truth.K) / r.K_se, (r.params.L - truth.L) / r.L_se]
                    )
                )
                cover = f"{int((z <= 3).sum())}/10"
            print(f"{seed:>4} {name:<24} {eK:>10.3f} {eL:>10.3f} {cover:>8} {tt:>7.2f}")
    t0 = time.perf_counter()
    full = greybox_identify(rec, truth.m, start=paper.params, per=("work", "step"))
    print(
        f"\ngrey-box pooled + per work (2 fits) + per step ({len(full.steps)} fits): "
        f"{time.perf_counter() - t0:.2f} s"
    )
    print("acceptance: grey-box K within 0.5 %, L within 3 %, fit under 10 s")


if __name__ == "__main__":
    main()
