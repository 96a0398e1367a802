"""The recording input of every command: a CSV, C3D or TRC file and its mapping (internal).

:func:`add_recording_arguments` adds the positional file and the options that map a C3D or
TRC file onto the model (the same spelling in every command); :func:`read_input` turns
them into a :class:`~myochain.io.Recording`. A command that takes a recording uses these
two and nothing else, so that a new option reaches every command at once.
"""

from __future__ import annotations

import argparse
import os

from .._messages import listing
from ..errors import MappingError, ParameterError
from ..signals import POSITIONS

__all__ = [
    "add_recording_arguments",
    "add_mapping_options",
    "input_mapping",
    "read_input",
    "check_options_apply",
    "fix_hint",
    "MAPPING_OPTIONS",
]

#: The command-line option of each part of a mapping (``MappingError.field``).
MAPPING_OPTIONS = {
    "markers": "--markers",
    "axis": "--axis",
    "reference_frame": "--reference-frame",
    "analog": "--analog",
    "scale": "--scale",
}

_GROUP_HELP = (
    "A C3D or TRC file names its markers and channels as the lab labelled them; these "
    "options say which are the model's. A file whose markers are labelled x0..x4 (and a "
    "C3D channel labelled P_ext) needs none; a CSV file never does. Options given here "
    "replace the same entries of --mapping. See 'myochain inspect FILE' for the labels."
)


def add_recording_arguments(
    parser: argparse.ArgumentParser,
    *,
    dest: str = "recording",
    metavar: str = "RECORDING",
    what: str = "recording",
) -> None:
    """Add the positional recording file and the mapping options.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    dest : str
        Attribute of the file's path.
    metavar : str
        Its name in the usage line.
    what : str
        What the file holds, for the help text.
    """
    parser.add_argument(
        dest,
        metavar=metavar,
        help=f"{what}: .csv (SI columns t, x0..x4, P_ext, ...), .c3d or .trc "
        "(markers mapped with --markers or --mapping)",
    )
    add_mapping_options(parser)


def add_mapping_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--mapping``, ``--markers``, ``--axis``, ``--reference-frame``, ``--analog`` and
    ``--scale`` in a group of their own.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    """
    g = parser.add_argument_group("C3D and TRC files", _GROUP_HELP)
    g.add_argument(
        "--mapping",
        metavar="MAPPING.JSON",
        help="mapping file for a study (JSON, or TOML on Python 3.11+): "
        '{"markers": {"x0": "RFA1", ..., "origin": "RLEL"}, "axis": [0, 0, 1], '
        '"reference_frame": 0, "analog": {"P_ext": "Force.Fz"}, "scale": {"P_ext": 250}}',
    )
    g.add_argument(
        "--markers",
        metavar="x0=L,...,x4=L[,origin=L]",
        help="which labelled markers are x0..x4 (insertion to origin end of the belly) and, "
        "optionally, the marker on the origin bone, e.g. "
        "x0=RFA1,x1=RFA2,x2=RFA3,x3=RFA4,x4=RFA5,origin=RLEL",
    )
    g.add_argument(
        "--axis",
        metavar="AX,AY,AZ",
        help="line of action in the file's coordinates, towards the origin (default: x0 to "
        "the origin marker, or to x4, at the reference frame); write --axis=-1,0,0 when the "
        "first number is negative",
    )
    g.add_argument(
        "--reference-frame",
        metavar="N",
        help="frame (0-based) of zero displacement (default 0)",
    )
    g.add_argument(
        "--analog",
        metavar="P_ext=CH[,emg1=CH]",
        help="C3D: which analog channels are P_ext and emg1..emg3, e.g. P_ext=Force.Fz,emg1=EMG1",
    )
    g.add_argument(
        "--scale",
        metavar="P_ext=F[,emg1=F]",
        help="C3D: factor to SI of a channel, e.g. P_ext=250 for 250 N per V (negative to "
        "reverse the sign); default: from the channel's unit (N, kN; V, mV)",
    )


def input_mapping(args: argparse.Namespace):  # noqa: ANN201 - RecordingMapping, imported here
    """The mapping of ``--mapping`` with the other mapping options over it.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of a parser given :func:`add_mapping_options`.

    Returns
    -------
    RecordingMapping
    """
    from ..io.mapping import RecordingMapping

    base = RecordingMapping.load(args.mapping) if args.mapping else RecordingMapping()
    mapping = base.updated(_options(args))
    missing = [n for n in POSITIONS if n not in mapping.markers]
    if mapping.markers and missing:
        given = "--markers" + (f" with {os.path.basename(args.mapping)}" if args.mapping else "")
        raise ParameterError(
            f"{given} names {listing(mapping.markers)} but not {listing(missing, 5)}: "
            "x0..x4 are all needed"
        )
    return mapping


def _options(args: argparse.Namespace):  # noqa: ANN202
    from ..io.mapping import RecordingMapping

    return RecordingMapping.from_options(
        markers=args.markers,
        axis=args.axis,
        reference_frame=args.reference_frame,
        analog=args.analog,
        scale=args.scale,
    )


def check_options_apply(args: argparse.Namespace, path: str) -> None:
    """Refuse mapping options that cannot apply to ``path`` (markers for a CSV file,
    analog channels for a CSV or TRC file); a mapping file's entries that do not apply are
    not used.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.
    path : str
        The recording file.
    """
    from ..io.readers import recording_format

    given = [
        o for o in ("markers", "axis", "reference_frame", "analog", "scale") if getattr(args, o)
    ]
    if not given:
        return
    try:
        _options(args).check_applies(recording_format(path), path)
    except MappingError as exc:
        names = ", ".join(MAPPING_OPTIONS[o] for o in given)
        raise MappingError(f"{exc} (given: {names})", field=exc.field) from None


def read_input(args: argparse.Namespace, path: str | None = None, *, require: tuple[str, ...] = ()):  # noqa: ANN201 - Recording, imported here
    """Read the recording named on the command line with its mapping.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of a parser given :func:`add_recording_arguments`.
    path : str, optional
        The file (default ``args.recording``).
    require : tuple of str
        Columns the command needs.

    Returns
    -------
    Recording

    Raises
    ------
    MappingError
        When the file lacks what the mapping names or a required column that a mapping
        gives; the message ends with the option that fixes it.
    """
    from ..io.readers import read_any

    path = args.recording if path is None else path
    mapping = input_mapping(args)
    check_options_apply(args, path)
    try:
        return read_any(path, mapping, require=require)
    except MappingError as exc:
        raise MappingError(f"{exc}; {fix_hint(exc, path, args.mapping)}", field=exc.field) from None


def fix_hint(exc: MappingError, path: str, mapping_file: str | None = None) -> str:
    """What to change on the command line for a :class:`~myochain.errors.MappingError`.

    Parameters
    ----------
    exc : MappingError
        The error (its ``field``).
    path : str
        The recording file.
    mapping_file : str, optional
        The ``--mapping`` file in use.

    Returns
    -------
    str
        E.g. ``"see `myochain inspect trial.c3d`, set --markers"``.
    """
    option = MAPPING_OPTIONS.get(exc.field)
    if option is None:
        return f"see `myochain inspect {path}`"
    where = f" (or in {os.path.basename(mapping_file)})" if mapping_file else ""
    if exc.field in ("markers", "analog"):
        return f"see `myochain inspect {path}`, set {option}{where}"
    return f"set {option}{where}"
