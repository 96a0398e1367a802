"""Runtime and accuracy of ``myochain identify`` (the command line, default options).

Three parts:

* **speed** (default): the command line's default on a 12-step, 1 kHz, 18 s protocol
  (1.5 s per step after a rest segment, 0.02 mm marker noise), best of ``--repeat`` runs
  (wall time, and the process's CPU time, which a machine shared with other jobs
  inflates less),
  beside the same fit with ``--per work,step`` and the paper method (eqs. 3-4), measured
  side by side in one run, with the ratios;
* **battery** (``--battery``): recordings with a laboratory's imperfections (a start
  already loaded, a load linear between samples at 250 and 100 Hz, ramps, overshoot, 2 %
  dynamometer noise, marker drift, masses given 2x too large, 2x too small and 1 % off),
  two muscles, the seeds given; prints case, worst K and L error, how many warnings the
  command gave, its verdict, the time (wall and CPU) and the problems found;
* **calibration** (``--calibration N``): over N seeds of the clean recording, the share of
  the 10 coefficients within 2 standard errors of the truth (target >= 90 %).

Run: ``python benchmarks/bench_identify.py [--repeat 3] [--battery --seeds 0,1]
[--calibration 20]``
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _lab_recordings import CASES, MUSCLE_A, MUSCLE_B, lab_recording  # noqa: E402

from myochain import Muscle  # noqa: E402

#: The masses given to the battery's mass cases, as factors of the true ones.
MASS_FACTORS = (2.0, 0.5, 1.01)
from myochain.cli import main as cli  # noqa: E402
from myochain.identification import simulate_protocol, stepwise_protocol  # noqa: E402


def run(argv: list[str]) -> tuple[int, float, str]:
    """Exit status, wall time (s) and standard error of one command."""
    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = cli(argv)
        except SystemExit as exc:
            status = int(exc.code or 0)
    return status, time.perf_counter() - t0, err.getvalue()


def identify(tmp: Path, rec, masses, *extra: str) -> tuple[int, float, str, dict | None]:
    """Run ``myochain identify`` on ``rec``: status, time, stderr, the JSON written."""
    path, out = tmp / "rec.csv", tmp / "p.json"
    rec.write_csv(path)
    out.unlink(missing_ok=True)
    m = ",".join(repr(float(v)) for v in masses)
    status, dt, err = run(["identify", str(path), "--out", str(out), "--masses", m, *extra])
    data = json.loads(out.read_text()) if status == 0 and out.exists() else None
    return status, dt, err, data


def errors(data: dict, truth) -> tuple[float, float]:
    """Worst relative K and L errors, %."""
    eK = 100 * np.max(np.abs(np.array(data["K"]) / truth.K - 1))
    eL = 100 * np.max(np.abs(np.array(data["L"]) / truth.L - 1))
    return float(eK), float(eL)


def speed(tmp: Path, repeat: int) -> None:
    truth = MUSCLE_A
    rec = simulate_protocol(
        Muscle(truth), stepwise_protocol(step_duration=1.5), noise_sd=2e-5, rng=0
    )
    print(f"protocol: {rec.t.size} samples, {rec.t[-1]:.1f} s, 12 steps, 1 kHz")
    rows = {}
    for label, extra in (
        ("default", ()),
        ("--per work,step", ("--per", "work,step")),
        ("--method paper", ("--method", "paper")),
    ):
        best = cpu = np.inf
        for _ in range(repeat):
            c0 = time.process_time()
            status, dt, _, data = identify(tmp, rec, truth.m, *extra)
            best, cpu = min(best, dt), min(cpu, time.process_time() - c0)
        eK, eL = errors(data, truth) if data else (np.nan, np.nan)
        rows[label] = best
        print(f"  {label:<18} {best:6.2f} s wall, {cpu:6.2f} s CPU (best of {repeat})  "
              f"worst K {eK:.3f} %, L {eL:.3f} %")  # fmt: skip
    base = rows["default"]
    for label, dt in rows.items():
        print(f"  ratio {label} / default: {dt / base:.2f}")


def battery(tmp: Path, seeds: list[int]) -> None:
    print(f"{'muscle':<6} {'case':<20} {'seed':>4} {'K %':>7} {'L %':>7} {'warned':>6} "
          f"{'verdict':>8} {'wall s':>7} {'CPU s':>6}  problems")  # fmt: skip
    for name, truth in (("A", MUSCLE_A), ("B", MUSCLE_B)):
        cases = [(case, kw, truth.m) for case, kw in CASES.items()]
        cases += [(f"masses {f:g}x", {}, f * truth.m) for f in MASS_FACTORS]
        for case, kw, masses in cases:
            for seed in seeds:
                rec = lab_recording(truth, seed=seed, **kw)
                c0 = time.process_time()
                status, dt, err, data = identify(tmp, rec, masses)
                cpu = time.process_time() - c0
                warned = sum("warning" in line for line in err.splitlines())
                if data is None:
                    line = err.strip().splitlines()[-1][:70] if err.strip() else ""
                    print(f"{name:<6} {case:<20} {seed:>4} refused ({status}) {dt:6.1f} s {line}")
                    continue
                eK, eL = errors(data, truth)
                verdict = data["diagnostics"]["verdict"]
                codes = ",".join(p["code"] for p in data["diagnostics"]["problems"]) or "-"
                print(f"{name:<6} {case:<20} {seed:>4} {eK:7.3f} {eL:7.2f} {warned:>6} "
                      f"{verdict:>8} {dt:7.1f} {cpu:6.1f}  {codes}", flush=True)  # fmt: skip
                for w in err.splitlines():
                    if "warning" in w:
                        print(f"       {w[:150]}")


def calibration(tmp: Path, n: int) -> None:
    for name, truth in (("A", MUSCLE_A), ("B", MUSCLE_B)):
        inside = total = 0
        for seed in range(100, 100 + n):
            rec = lab_recording(truth, seed=seed)
            _, _, _, data = identify(tmp, rec, truth.m, "--per", "none")
            z = np.concatenate(
                [
                    (np.array(data["K"]) - truth.K) / np.array(data["K_se"]),
                    (np.array(data["L"]) - truth.L) / np.array(data["L_se"]),
                ]
            )
            inside += int(np.sum(np.abs(z) <= 2))
            total += z.size
        print(f"muscle {name}: {inside}/{total} = {100 * inside / total:.1f} % within 2 SE "
              f"over {n} seeds (target >= 90 %)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per timing (best is shown)")
    ap.add_argument("--battery", action="store_true", help="run the imperfection battery")
    ap.add_argument("--seeds", default="0", help="battery seeds, comma-separated")
    ap.add_argument("--calibration", type=int, default=0, help="seeds of the SE calibration")
    ap.add_argument("--no-speed", action="store_true", help="skip the timing")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_speed:
            speed(Path(tmp), args.repeat)
        if args.battery:
            battery(Path(tmp), [int(s) for s in args.seeds.split(",")])
        if args.calibration:
            calibration(Path(tmp), args.calibration)


if __name__ == "__main__":
    main()
