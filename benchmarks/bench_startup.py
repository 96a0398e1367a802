"""Start-up time: ``import myochain`` and ``myochain --help`` against ``python -c pass``.

Each command runs in a fresh interpreter, the three interleaved, ``REPEATS`` times; prints
the best wall time of each and its difference from ``python -c pass``. Run it twice to
see both cases of bytecode caching: as it is (``.pyc`` files written and reused), and
with ``PYTHONDONTWRITEBYTECODE=1`` after removing ``src/myochain/**/__pycache__`` (every
start compiles myochain's modules again).

Run: ``python benchmarks/bench_startup.py [--src DIR]`` (``--src`` points at another
checkout's ``src`` to compare, e.g. an earlier version).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

REPEATS = 7

COMMANDS = {
    "python -c pass": "pass",
    "import myochain": "import myochain",
    "myochain --help": (
        "import sys, io, contextlib\n"
        "from myochain.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
    ),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", help="the src folder to import myochain from")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    if args.src:
        env["PYTHONPATH"] = os.path.abspath(args.src)
    best = {k: float("inf") for k in COMMANDS}
    for _ in range(REPEATS):
        for name, code in COMMANDS.items():
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], env=env, check=True)
            best[name] = min(best[name], time.perf_counter() - t0)
    cache = "off" if env.get("PYTHONDONTWRITEBYTECODE") else "on"
    print(f"best of {REPEATS}; bytecode writing {cache}; src {args.src or '(installed)'}")
    for name, seconds in best.items():
        extra = seconds - best["python -c pass"]
        print(f"  {name:16s} {seconds:6.3f} s   (+{extra:.3f} s over python -c pass)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
