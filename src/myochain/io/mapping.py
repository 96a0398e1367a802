"""What a lab's file holds, in the model's terms: the mapping of a C3D or TRC recording.

A C3D or TRC file names its markers and analog channels as the lab labelled them
(``RFA1``, ``Force.Fz``, ...). A :class:`RecordingMapping` says which markers are the
model's ``x0..x4`` and the origin, the line of action and the reference frame, which analog
channels are ``P_ext`` and ``emg1..emg3``, and the factor that converts a channel to SI
(N per V of a dynamometer's amplifier, say). One mapping usually serves a whole study; it
is kept in a small file (:meth:`RecordingMapping.load`, :meth:`RecordingMapping.save`)::

    {
      "markers": {"x0": "RFA1", "x1": "RFA2", "x2": "RFA3", "x3": "RFA4", "x4": "RFA5",
                  "origin": "RLEL"},
      "axis": [0, 0, 1],
      "reference_frame": 0,
      "analog": {"P_ext": "Force.Fz", "emg1": "EMG1"},
      "scale": {"P_ext": 250}
    }

Every entry is optional. A file whose markers are labelled ``x0..x4`` needs no
``markers``; a C3D channel labelled ``P_ext`` (or ``emg1``...) needs no ``analog`` entry.
The same content is read from TOML (``.toml``; needs Python 3.11's :mod:`tomllib` or the
``tomli`` package on 3.10).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from .._messages import listing
from .._text import decode_utf8
from ..errors import MappingError, ParameterError, ParameterTypeError
from ..signals import POSITIONS
from .projection import MarkerMap, literal_marker_map

__all__ = ["RecordingMapping", "MAPPING_KEYS", "MARKER_KEYS", "ANALOG_COLUMNS"]

#: Keys of a mapping file.
MAPPING_KEYS = ("markers", "axis", "reference_frame", "analog", "scale", "description")
#: Keys of its ``markers`` entry.
MARKER_KEYS = (*POSITIONS, "origin")
#: Recording columns that analog channels usually give (others are allowed, not ``t`` or
#: ``x0..x4``).
ANALOG_COLUMNS = ("P_ext", "emg1", "emg2", "emg3")


def _pairs(text: str, what: str, example: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not key or not value:
            raise ParameterError(f"{what} item {item.strip()!r} must look like {example}")
        if key in out:
            raise ParameterError(f"{what} names {key!r} twice")
        out[key] = value
    return out


def _number(text: object, what: str) -> float:
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {text!r}")
    return value


@dataclass(frozen=True)
class RecordingMapping:
    """Which markers and channels of a C3D or TRC file are the model's signals.

    Parameters
    ----------
    markers : mapping of str to str
        ``x0..x4`` (and optionally ``origin``) to marker labels of the file. Empty: the
        file's markers labelled ``x0..x4``, if it has them.
    axis : sequence of 3 floats, optional
        Line of action in the file's coordinates, from the insertion towards the origin
        (default: from ``x0`` to the origin marker, or to ``x4``, at the reference frame).
    reference_frame : int, optional
        Frame (0-based) of zero displacement (default 0).
    analog : mapping of str to str
        Recording column (``P_ext``, ``emg1..emg3``, or another name) to C3D analog channel
        label. A channel labelled as the column itself is mapped without an entry.
    scale : mapping of str to float
        Factor that converts a mapped channel to SI (e.g. 250 N per V for ``P_ext``;
        negative to reverse the sign), overriding the channel's unit.
    description : str
        Free text (the study, the marker set).
    source : str, optional
        The file the mapping was read from, for messages.

    Examples
    --------
    >>> m = RecordingMapping.from_options(markers="x0=A,x1=B,x2=C,x3=D,x4=E,origin=O",
    ...                                   analog="P_ext=Force.Fz", scale="P_ext=250")
    >>> m.to_dict()["scale"]
    {'P_ext': 250.0}
    """

    markers: Mapping[str, str] = field(default_factory=dict)
    axis: tuple[float, float, float] | None = None
    reference_frame: int | None = None
    analog: Mapping[str, str] = field(default_factory=dict)
    scale: Mapping[str, float] = field(default_factory=dict)
    description: str = ""
    source: str | None = None

    def __post_init__(self) -> None:
        where = self.source or "mapping"
        markers = self._str_map(self.markers, "markers", where)
        unknown = [k for k in markers if k not in MARKER_KEYS]
        if unknown:
            raise ParameterError(
                f"{where}: markers has unknown key(s) {listing(unknown)}; expected x0..x4, origin"
            )
        analog = self._str_map(self.analog, "analog", where)
        bad = [k for k in analog if k in ("t", *POSITIONS)]
        if bad:
            raise ParameterError(
                f"{where}: analog maps recording columns to channels; {listing(bad)} "
                "cannot come from a channel (x0..x4 come from markers)"
            )
        if not isinstance(self.scale, Mapping):
            raise ParameterTypeError(f"{where}: scale must map columns to numbers")
        scale = {}
        for k, v in self.scale.items():
            if isinstance(v, bool):
                raise ParameterError(f"{where}: scale of {k!r} must be a number, got {v!r}")
            scale[str(k)] = _number(v, f"{where}: scale of {k!r}")
            if scale[k] == 0:
                raise ParameterError(f"{where}: scale of {k!r} must not be 0")
        axis = self.axis
        if axis is not None:
            try:
                values = tuple(_number(a, f"{where}: axis") for a in axis)  # type: ignore[union-attr]
            except TypeError:
                values = ()
            if len(values) != 3 or not any(values):
                raise ParameterError(
                    f"{where}: axis must be 3 numbers, not all 0 (e.g. 0,0,1), got {axis!r}"
                )
            axis = values  # type: ignore[assignment]
        ref = self.reference_frame
        if ref is not None and (isinstance(ref, bool) or not isinstance(ref, int)):
            if isinstance(ref, float) and ref.is_integer():
                ref = int(ref)
            else:
                raise ParameterError(f"{where}: reference_frame must be an integer, got {ref!r}")
        if not isinstance(self.description, str):
            raise ParameterTypeError(f"{where}: description must be text")
        object.__setattr__(self, "markers", markers)
        object.__setattr__(self, "analog", analog)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "reference_frame", ref)

    @staticmethod
    def _str_map(value: object, name: str, where: str) -> dict[str, str]:
        if not isinstance(value, Mapping):
            raise ParameterTypeError(
                f"{where}: {name} must map names to labels, got {type(value).__name__}"
            )
        out = {}
        for k, v in value.items():
            if not isinstance(k, str) or not isinstance(v, str) or not k or not v.strip():
                raise ParameterError(f"{where}: {name} must map names to labels, got {k!r}: {v!r}")
            out[k] = v.strip()
        return out

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str | None = None) -> RecordingMapping:
        """A mapping from the content of a mapping file.

        Parameters
        ----------
        data : mapping
            Keys among :data:`MAPPING_KEYS`; ``markers`` may also be the text
            ``"x0=A,x1=B,...,origin=O"``.
        source : str, optional
            Where the content came from, for messages.

        Returns
        -------
        RecordingMapping

        Raises
        ------
        ParameterError
            On an unknown key or a malformed entry; the message names the file and key.
        """
        where = source or "mapping"
        if not isinstance(data, Mapping):
            raise ParameterError(f"{where}: a mapping must be an object with keys {MAPPING_KEYS}")
        unknown = [k for k in data if k not in MAPPING_KEYS]
        if unknown:
            raise ParameterError(
                f"{where}: unknown key(s) {listing(unknown)}; expected {listing(MAPPING_KEYS, 6)}"
            )
        markers = data.get("markers", {})
        if isinstance(markers, str):
            markers = _pairs(markers, f"{where}: markers", "x0=LABEL")
        return cls(
            markers=markers,
            axis=data.get("axis"),
            reference_frame=data.get("reference_frame"),
            analog=data.get("analog", {}),
            scale=data.get("scale", {}),
            description=data.get("description", ""),
            source=source,
        )

    @classmethod
    def from_options(
        cls,
        *,
        markers: str | None = None,
        axis: str | None = None,
        reference_frame: str | int | None = None,
        analog: str | None = None,
        scale: str | None = None,
    ) -> RecordingMapping:
        """A mapping from the text of the command-line options.

        Parameters
        ----------
        markers : str, optional
            ``"x0=RFA1,x1=RFA2,x2=RFA3,x3=RFA4,x4=RFA5,origin=RLEL"`` (``--markers``);
            ``axis=ax:ay:az`` and ``reference_frame=N`` items are accepted too.
        axis : str, optional
            ``"0,0,1"`` (``--axis``).
        reference_frame : str or int, optional
            ``--reference-frame``.
        analog : str, optional
            ``"P_ext=Force.Fz,emg1=EMG1"`` (``--analog``).
        scale : str, optional
            ``"P_ext=250,emg1=0.001"`` (``--scale``), factors to SI.

        Returns
        -------
        RecordingMapping

        Raises
        ------
        ParameterError
            If an option is malformed; the message names it.
        """
        marker_items = _pairs(markers, "--markers", "x0=LABEL") if markers else {}
        ax = marker_items.pop("axis", None)
        ax = ax.replace(":", ",") if ax is not None else None
        ref: object = marker_items.pop("reference_frame", None)
        if axis is not None:
            ax = axis
        if reference_frame is not None:
            ref = reference_frame
        axis_values = None
        if ax is not None:
            parts = [p for p in ax.replace(" ", ",").split(",") if p]
            axis_values = tuple(_number(p, "--axis") for p in parts)
            if len(axis_values) != 3:
                raise ParameterError(f"--axis needs 3 numbers ax,ay,az, got {ax!r}")
        if ref is not None:
            try:
                ref = int(str(ref))
            except ValueError:
                raise ParameterError(
                    f"--reference-frame must be a frame number, got {ref!r}"
                ) from None
        scales = {}
        if scale:
            scales = {
                k: _number(v, f"--scale {k}")
                for k, v in _pairs(scale, "--scale", "P_ext=250").items()
            }
        unknown = [k for k in marker_items if k not in MARKER_KEYS]
        if unknown:
            raise ParameterError(
                f"--markers names {listing(unknown)}; expected x0..x4, origin, axis, "
                "reference_frame"
            )
        return cls(
            markers=marker_items,
            axis=axis_values,  # type: ignore[arg-type]
            reference_frame=ref,  # type: ignore[arg-type]
            analog=_pairs(analog, "--analog", "P_ext=CHANNEL") if analog else {},
            scale=scales,
            source="the command line",
        )

    @classmethod
    def from_marker_map(cls, markers: MarkerMap) -> RecordingMapping:
        """The marker part of a mapping from a :class:`~myochain.io.MarkerMap`.

        Parameters
        ----------
        markers : MarkerMap
            Labels, axis and reference frame.

        Returns
        -------
        RecordingMapping
        """
        if not isinstance(markers, MarkerMap):
            raise ParameterTypeError(f"markers must be a MarkerMap, got {type(markers).__name__}")
        labels = dict(zip(MARKER_KEYS, markers.labels, strict=False))
        return cls(markers=labels, axis=markers.axis, reference_frame=markers.reference_frame)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RecordingMapping:
        """Read a mapping file: JSON, or TOML for a ``.toml`` file.

        Parameters
        ----------
        path : path-like
            The mapping file of the study (``.json``, or ``.toml``).

        Returns
        -------
        RecordingMapping

        Raises
        ------
        ParameterError
            If the file is not valid JSON/TOML or an entry is malformed; the message names
            the file, and the line for a syntax error.
        """
        where = os.fspath(path)
        with open(path, "rb") as fh:
            text = decode_utf8(fh.read(), where, ParameterError, "a JSON or TOML mapping file")
        if where.lower().endswith(".toml"):
            try:
                import tomllib
            except ImportError:  # Python 3.10
                try:
                    import tomli as tomllib  # type: ignore[no-redef]
                except ImportError:
                    raise ParameterError(
                        f"{where}: TOML mapping files need Python 3.11 or the tomli package "
                        "(pip install tomli); or write the mapping as JSON"
                    ) from None
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError as exc:
                raise ParameterError(f"{where}: not valid TOML: {exc}") from None
        else:
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ParameterError(
                    f"{where}, line {exc.lineno}, column {exc.colno}: not valid JSON: {exc.msg}"
                ) from None
        return cls.from_dict(data, source=where)

    @classmethod
    def coerce(cls, mapping: object, name: str = "mapping") -> RecordingMapping:
        """A :class:`RecordingMapping` from any form the readers take.

        Parameters
        ----------
        mapping : RecordingMapping, mapping, path-like or None
            A mapping, the content of a mapping file, the file's path, or None (empty).
        name : str
            The caller's parameter name, for the error message.

        Returns
        -------
        RecordingMapping
        """
        if mapping is None:
            return cls()
        if isinstance(mapping, RecordingMapping):
            return mapping
        if isinstance(mapping, (str, os.PathLike)):
            return cls.load(mapping)
        if isinstance(mapping, Mapping):
            return cls.from_dict(mapping)
        raise ParameterTypeError(
            f"{name} must be a RecordingMapping, a dict or a mapping file's path, "
            f"got {type(mapping).__name__}"
        )

    def updated(self, other: RecordingMapping) -> RecordingMapping:
        """This mapping with the entries that ``other`` gives replacing its own.

        Parameters
        ----------
        other : RecordingMapping
            E.g. the command-line options over a study's mapping file: each marker,
            channel and scale that ``other`` names replaces this one's, the others stay.

        Returns
        -------
        RecordingMapping
        """
        return replace(
            self,
            markers={**self.markers, **other.markers},
            axis=other.axis if other.axis is not None else self.axis,
            reference_frame=(
                other.reference_frame if other.reference_frame is not None else self.reference_frame
            ),
            analog={**self.analog, **other.analog},
            scale={**self.scale, **other.scale},
            description=other.description or self.description,
            source=_joined(other.source, self.source),
        )

    # -- use ---------------------------------------------------------------------------
    @property
    def has_marker_options(self) -> bool:
        """True if the mapping says anything about markers (labels, axis or frame)."""
        return bool(self.markers) or self.axis is not None or self.reference_frame is not None

    def marker_map(self, labels: list[str], where: str) -> MarkerMap | None:
        """The marker map for a file whose markers are ``labels``.

        Parameters
        ----------
        labels : list of str
            The file's marker labels.
        where : str
            The file, for messages.

        Returns
        -------
        MarkerMap or None
            From ``markers``; without them the file's markers labelled ``x0..x4`` (with
            this mapping's axis and reference frame), or None if it has none.

        Raises
        ------
        MappingError
            If ``markers`` does not name all of ``x0..x4``, or an axis or reference frame
            is given for a file that has no markers to apply it to.
        """
        ref = 0 if self.reference_frame is None else self.reference_frame
        if not self.markers:
            found = literal_marker_map(labels, axis=self.axis, reference_frame=ref)
            if found is None and (self.axis is not None or self.reference_frame is not None):
                raise MappingError(
                    f"{where}: an axis or reference frame needs markers x0..x4; the file's "
                    f"are {listing(labels)}",
                    field="markers",
                )
            return found
        missing = [k for k in POSITIONS if k not in self.markers]
        if missing:
            raise MappingError(
                f"{where}: the marker mapping names {listing(self.markers)} but not "
                f"{listing(missing)}",
                field="markers",
            )
        try:
            return MarkerMap(
                *(self.markers[k] for k in POSITIONS),
                origin=self.markers.get("origin"),
                axis=self.axis,
                reference_frame=ref,
            )
        except ParameterError as exc:
            raise MappingError(f"{where}: {exc}", field="markers") from None

    def to_dict(self) -> dict[str, Any]:
        """The content of a mapping file (entries that are set).

        Returns
        -------
        dict
            JSON types; :meth:`from_dict` reads it back.
        """
        out: dict[str, Any] = {}
        if self.description:
            out["description"] = self.description
        if self.markers:
            out["markers"] = dict(self.markers)
        if self.axis is not None:
            out["axis"] = list(self.axis)
        if self.reference_frame is not None:
            out["reference_frame"] = self.reference_frame
        if self.analog:
            out["analog"] = dict(self.analog)
        if self.scale:
            out["scale"] = dict(self.scale)
        return out

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the mapping as a JSON file (completely or not at all).

        Parameters
        ----------
        path : path-like
            Output file.
        """
        from .atomic import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    def check_applies(self, kind: str, where: str) -> None:
        """Refuse the parts of the mapping that a file of this kind cannot use.

        Parameters
        ----------
        kind : {"CSV", "TRC", "C3D"}
            The file's format.
        where : str
            The file, for messages.

        Raises
        ------
        MappingError
            Markers for a CSV file (its ``x0..x4`` columns are used as they are); analog
            channels or scales for a CSV or TRC file (which have no analog channels).
        """
        if kind == "CSV" and self.has_marker_options:
            raise MappingError(
                f"{where}: a CSV recording has its x0..x4 columns (m); markers, axis and "
                "reference frame apply to C3D and TRC files",
                field="markers",
            )
        if kind in ("CSV", "TRC") and (self.analog or self.scale):
            raise MappingError(
                f"{where}: a {kind} file has no analog channels; analog and scale apply to "
                "C3D files",
                field="analog",
            )


def _joined(over: str | None, under: str | None) -> str | None:
    if over and under:
        return f"{over} over {under}"
    return over or under
