"""``myochain batch``: the same steps on every recording in a folder."""

from __future__ import annotations

import argparse
import contextlib
import functools
import glob
import os
import sys
from collections.abc import Iterator

from .._messages import one_line
from ..batch.builtin import BUILTIN_STEPS
from ..errors import ParameterError
from ._common import add_params_option, ensure_parent, load_params
from ._console import say

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch",
        help="run steps on every recording in a folder, locally or on a cluster",
        description="Read every recording (CSV, TRC, C3D) in DIR that matches --pattern, run "
        "the steps on each, and write one row of results per trial. A trial that fails is "
        "reported by name and the others go on; the exit status is 1 if any failed.",
    )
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
    p.add_argument(
        "--markers",
        metavar="MAP",
        help="for TRC/C3D: x0=LABEL,x1=...,x4=LABEL[,origin=LABEL][,axis=ax:ay:az]",
    )
    p.add_argument(
        "--analog",
        metavar="MAP",
        help="for C3D: column=channel pairs, e.g. P_ext=Force,emg1=EMG1",
    )
    add_params_option(p)
    p.add_argument("--out", metavar="RESULTS.CSV", help="write the results table to this CSV")
    p.add_argument(
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,  # the top-level --quiet's default holds
        help="no progress bar (failed trials are still named)",
    )
    p.set_defaults(func=run)


def _analog(text: str | None) -> dict[str, str] | None:
    if text is None:
        return None
    out: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not key or not value:
            raise ParameterError(f"--analog item {item!r} must look like P_ext=CHANNEL")
        out[key] = value
    return out


@contextlib.contextmanager
def _executor(args: argparse.Namespace) -> Iterator[object]:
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
        from ..batch.pool import local_pool

        with local_pool(args.jobs) as pool:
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
    from ..io.projection import MarkerMap

    steps: list[object] = [s.strip() for s in args.steps.split(",") if s.strip()]
    if args.params is not None:  # the built-in steps that use coefficients get them
        params = load_params(args.params)
        given = {
            "simulate": functools.partial(simulate_check, params=params),
            "invert": functools.partial(invert_forces, params=params),
            "identify": functools.partial(identify, masses=params.m),
        }
        steps = [(s, given[s]) if s in given else s for s in steps]
    markers = MarkerMap.from_string(args.markers) if args.markers else None
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(paths), desc="myochain batch", unit="trial", file=sys.stderr)

    def progress(trial, done: int, total: int) -> None:
        if bar is not None:
            bar.update(1)
        if not trial.ok:
            say(one_line(f"myochain batch: {trial.name} FAILED: {trial.error}"))

    try:
        with _executor(args) as executor:
            result = process_many(
                paths,
                steps,
                executor,  # type: ignore[arg-type]
                markers=markers,
                analog=_analog(args.analog),
                progress=progress,
            )
    finally:
        if bar is not None:
            bar.close()
    table = result.to_pandas()
    if args.out:
        from ..io.atomic import atomic_write

        ensure_parent(args.out)
        # Floats as repr() writes them: the shortest text that reads back exactly.
        atomic_write(args.out, lambda fh: table.to_csv(fh, index=False, lineterminator="\n"))
        print(f"wrote {args.out}: {len(table)} trial(s)")
    else:
        print(table.drop(columns=["source", "error"]).to_string(index=False))
    print(result)
    return 0 if result.ok else 1
