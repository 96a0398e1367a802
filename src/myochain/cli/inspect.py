"""``myochain inspect``: what a recording file holds, to write its mapping."""

from __future__ import annotations

import argparse

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]


HELP = "list the markers, analog channels, rates and gaps of a CSV, C3D or TRC file"
DESCRIPTION = (
    "List what a recording file holds: for C3D and TRC the marker labels "
    "with their gaps (frames missing: empty, NaN, or marked invalid by a negative C3D "
    "residual; the longest gap; the first frame present), the analog channels of a C3D "
    "file with units, rate and range, the marker rate, frame count and duration; for "
    "CSV the columns with their units (from the sidecar). With that, write the "
    "--markers/--analog/--scale options or a --mapping file of the other commands."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of this command to its parser *p*."""
    p.add_argument("file", metavar="FILE", help=".csv, .c3d or .trc file")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the contents as JSON on stdout (for scripts) instead of the tables",
    )


def run(args: argparse.Namespace) -> int:
    from ..io.contents import inspect_file

    contents = inspect_file(args.file)
    if args.json:
        import json

        print(json.dumps(contents.to_dict(), indent=2))
    else:
        print(contents.summary())
    return 0
