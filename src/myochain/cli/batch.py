"""``myochain batch``: the same steps on every recording in a folder."""

from __future__ import annotations

import argparse
import contextlib
import functools
import glob
import importlib
import os
import sys
import threading
from collections.abc import Iterator

from .._messages import one_line
from ..batch.builtin import BUILTIN_STEPS
from ..errors import ParameterError
from ._console import say
from ._params import add_params_option, load_params
from ._recording import add_mapping_options, check_options_apply, input_mapping

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


HELP = "run steps on every recording in a folder, locally or on a cluster"
DESCRIPTION = (
    "Read every recording (CSV, TRC, C3D) in DIR that matches --pattern, run "
    "the steps on each, and write one row of results per trial. TRC and C3D trials are "
    "mapped by one --mapping file for the study (and the options that override it). A "
    "trial that fails is reported by name and the others go on; the exit status is 1 if "
    "any failed."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    p.add_argument("dir", metavar="DIR", help="folder with the recordings")
    p.add_argument(
        "--pattern",
        default="*.csv",
        help="glob of the files in DIR, e.g. '*.c3d' or '**/*.trc' (default '*.csv')",
    )
    p.add_argument(
        "--steps",
        default="summary",
        metavar="A,B",
        help="comma-separated steps: built-in ("
        + ", ".join(sorted(BUILTIN_STEPS))
        + ") or package.module:function (default summary)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="local worker processes (default 1: serial)",
    )
    where.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster (scheduler address, or 'local' for a local cluster); "
        "needs the dask extra",
    )
    add_params_option(p)
    add_mapping_options(p)
    p.add_argument("--out", metavar="RESULTS.CSV", help="write the results table to this CSV")
    p.add_argument(
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,  # the top-level --quiet's default holds
        help="no progress bar (failed trials are still named)",
    )


@contextlib.contextmanager
def _executor(args: argparse.Namespace, steps: list[object]) -> Iterator[object]:
    if args.dask is not None:
        try:
            import distributed
        except ImportError:
            raise ParameterError(
                "--dask needs dask.distributed: pip install 'dask[distributed]' (or '.[dask]' in a clone of myochain)"
            ) from None
        if args.dask == "local":
            with (
                distributed.LocalCluster(dashboard_address=None) as cluster,
                distributed.Client(cluster) as client,
            ):
                yield client.get_executor()
        else:
            with distributed.Client(args.dask) as client:
                yield client.get_executor()
    elif args.jobs > 1:
        from ..batch.builtin import worker_modules
        from ..batch.pool import local_pool

        with local_pool(args.jobs, worker_modules(steps)) as pool:
            yield pool
    elif args.jobs < 1:
        raise ParameterError(f"--jobs must be at least 1, got {args.jobs}")
    else:
        yield None


def run(args: argparse.Namespace) -> int:
    if not os.path.isdir(args.dir):
        raise ParameterError(f"{args.dir}: not a folder")
    paths = sorted(
        p
        for p in glob.glob(os.path.join(glob.escape(args.dir), args.pattern), recursive=True)
        if os.path.isfile(p)
    )
    if not paths:
        raise ParameterError(f"{args.dir}: no file matches {args.pattern!r}")
    from ..batch import identify, invert_forces, process_many, simulate_check

    mapping = input_mapping(args)
    for path in paths:
        check_options_apply(args, path)

    steps: list[object] = [s.strip() for s in args.steps.split(",") if s.strip()]
    if args.params is not None:  # the built-in steps that use coefficients get them
        params = load_params(args.params)
        given = {
            "simulate": functools.partial(simulate_check, params=params),
            "invert": functools.partial(invert_forces, params=params),
            "identify": functools.partial(identify, masses=params.m),
        }
        steps = [(s, given[s]) if s in given else s for s in steps]
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(paths), desc="myochain batch", unit="trial", file=sys.stderr)

    def progress(trial, done: int, total: int) -> None:
        if bar is not None:
            bar.update(1)
        if not trial.ok:
            line = f"myochain batch: {trial.name} FAILED: {trial.error}"
            say(one_line(line, paths=[trial.source] if trial.source else []))

    warm = None
    if args.jobs > 1 or args.dask is not None:
        # The table at the end needs pandas, which only the workers import otherwise: it
        # is imported here while they start (the forkserver imports on the other core),
        # not after the last trial (0.5 s idle, 2 s on a busy machine).
        warm = threading.Thread(target=importlib.import_module, args=("pandas",), daemon=True)
        warm.start()
    try:
        with _executor(args, steps) as executor:
            result = process_many(
                paths,
                steps,
                executor,  # type: ignore[arg-type]
                mapping=mapping,
                progress=progress,
            )
    finally:
        if bar is not None:
            bar.close()
    if warm is not None:
        warm.join()
    table = result.to_pandas()
    if args.out:
        from ..io.atomic import atomic_write

        # Floats as repr() writes them: the shortest text that reads back exactly.
        atomic_write(args.out, lambda fh: table.to_csv(fh, index=False, lineterminator="\n"))
        print(f"wrote {args.out}: {len(table)} trial(s)")
    else:
        print(table.drop(columns=["source", "error"]).to_string(index=False))
    print(result)
    return 0 if result.ok else 1
