"""Check a C3D file's header and parameter section before a native reader sees it.

A C3D file (c3d.org, "The C3D File Format User Guide") is a sequence of 512-byte blocks:
a header block, the parameter section (``n`` blocks from the block named by the header's
first byte) and the data section (from the block in header word 9). The header also
declares the first and last frame (words 4-5), the number of points (word 2), the analog
measurements per frame (word 3, channels x samples; word 10 gives the samples per frame)
and the scale factor (words 7-8, float32: negative for float storage, 4-byte words,
otherwise 2-byte integers).

A native reader given a truncated or corrupted file can crash, loop forever, or return
fewer frames than declared; :func:`check_c3d_layout` walks the same structures in plain
Python and refuses, with :class:`~myochain.errors.RecordingError`, any file whose
declared layout does not fit in its bytes.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass, field

from ..errors import RecordingError

__all__ = ["C3DLayout", "check_c3d_layout"]

BLOCK = 512
#: The second byte of a C3D file.
KEY = 0x50
#: Processor types of the parameter section: Intel and DEC (little-endian integers).
_INTEL, _DEC, _MIPS = 84, 85, 86
#: Parameter data types: char, byte, int16, float32 (their size in bytes is the absolute value).
_TYPES = (-1, 1, 2, 4)
#: The C3D specification allows up to 7 dimensions per parameter.
_MAX_DIMS = 7


@dataclass
class C3DLayout:
    """What the header and parameter section of a C3D file declare."""

    processor: int
    n_points: int
    analog_per_frame: int
    analog_samples: int
    first_frame: int
    last_frame: int
    n_frames: int
    scale_factor: float
    data_start_block: int
    frame_rate: float
    parameters: dict[tuple[str, str], tuple[int, tuple[int, ...], bytes]] = field(
        default_factory=dict
    )

    @property
    def word_size(self) -> int:
        """Bytes per stored value: 4 for float data, 2 for integer data."""
        return 4 if self.scale_factor < 0 else 2

    def numbers(self, group: str, name: str) -> list[float] | None:
        """Numeric values of parameter ``group:name`` (None if absent or a char parameter)."""
        entry = self.parameters.get((group, name))
        if entry is None or entry[0] == -1:
            return None
        kind, _, raw = entry
        if kind == 1:
            return [float(v) for v in raw]
        if kind == 2:
            return [float(v) for (v,) in struct.iter_unpack("<h", raw)]
        return [_float32(raw[i : i + 4], self.processor) for i in range(0, len(raw), 4)]


def _float32(raw: bytes, processor: int) -> float:
    if processor == _DEC:
        # DEC F-float: the two 16-bit words swapped and an exponent bias larger by 2.
        return struct.unpack("<f", raw[2:4] + raw[0:2])[0] / 4.0
    return struct.unpack("<f", raw)[0]


def _refuse(where: str, what: str) -> RecordingError:
    # The same wording as a failure inside ezc3d: either way the file cannot be read.
    return RecordingError(f"{where}: ezc3d cannot read the file: {what}")


def _parse_parameters(
    where: str, fh, start: int, end: int
) -> dict[tuple[str, str], tuple[int, tuple[int, ...], bytes]]:
    """Walk the group and parameter records in bytes ``[start, end)`` of the file."""
    fh.seek(start)
    section = fh.read(end - start)
    if len(section) != end - start:
        raise _refuse(
            where,
            f"truncated: the parameter section declares {(end - start) // BLOCK} block(s) "
            f"(bytes {start} to {end}) but the file has {start + len(section)} bytes",
        )
    groups: dict[int, str] = {}
    records: list[tuple[int, str, int, tuple[int, ...], bytes]] = []
    pos = 4
    n = len(section)

    def need(k: int, what: str) -> None:
        if pos + k > n:
            raise _refuse(
                where,
                f"parameter section, byte {start + pos}: {what} runs past the end of the "
                f"parameter section (byte {end})",
            )

    while True:
        need(1, "a record")
        name_len = struct.unpack_from("<b", section, pos)[0]
        if name_len == 0:
            break
        need(2, "a record")
        ident = struct.unpack_from("<b", section, pos + 1)[0]
        if ident == 0:
            raise _refuse(where, f"parameter section, byte {start + pos}: group id 0")
        record = pos
        pos += 2
        need(abs(name_len) + 2, "a name")
        name = section[pos : pos + abs(name_len)].decode("latin-1").strip()
        pos += abs(name_len)
        offset = struct.unpack_from("<H", section, pos)[0]
        next_pos = pos + offset
        pos += 2
        if ident < 0:
            need(1, f"group {name!r}")
            desc_len = section[pos]
            pos += 1
            need(desc_len, f"the description of group {name!r}")
            pos += desc_len
            groups[-ident] = name
        else:
            need(2, f"parameter {name!r}")
            kind = struct.unpack_from("<b", section, pos)[0]
            ndim = section[pos + 1]
            pos += 2
            if kind not in _TYPES:
                raise _refuse(
                    where,
                    f"parameter section, byte {start + record}: parameter {name!r} has "
                    f"data type {kind} (not one of {list(_TYPES)})",
                )
            if ndim > _MAX_DIMS:
                raise _refuse(
                    where,
                    f"parameter section, byte {start + record}: parameter {name!r} has "
                    f"{ndim} dimensions (at most {_MAX_DIMS})",
                )
            need(ndim, f"the dimensions of parameter {name!r}")
            dims = tuple(section[pos : pos + ndim])
            pos += ndim
            size = abs(kind) * math.prod(dims)
            need(size, f"the values of parameter {name!r}")
            raw = bytes(section[pos : pos + size])
            pos += size
            need(1, f"parameter {name!r}")
            desc_len = section[pos]
            pos += 1
            need(desc_len, f"the description of parameter {name!r}")
            pos += desc_len
            records.append((ident, name, kind, dims, raw))
        if offset == 0:
            break
        if next_pos < pos:
            raise _refuse(
                where,
                f"parameter section, byte {start + record}: record {name!r} points back "
                f"into itself (next record at byte {start + next_pos})",
            )
        pos = next_pos
    params: dict[tuple[str, str], tuple[int, tuple[int, ...], bytes]] = {}
    for ident, name, kind, dims, raw in records:
        params[(groups.get(ident, ""), name)] = (kind, dims, raw)
    return params


def check_c3d_layout(path: str | os.PathLike[str]) -> C3DLayout:
    """Read and check the header and parameter section of the C3D file ``path``.

    Returns
    -------
    C3DLayout
        The declared layout.

    Raises
    ------
    RecordingError
        If the file is not C3D, its parameter section is truncated or malformed, or its
        data section (frames x (points x 4 + analog measurements) x word size bytes from
        the data start block) does not fit in the file; the message names the file.
    """
    where = os.fspath(path)
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        header = fh.read(BLOCK)
        if len(header) < 2 or header[1] != KEY:
            raise RecordingError(f"{where}, byte 2: not a C3D file (header key is not 0x50)")
        if len(header) < BLOCK:
            raise _refuse(
                where, f"truncated: the header needs {BLOCK} bytes but the file has {size}"
            )
        param_block = header[0]
        if param_block < 2:
            raise _refuse(
                where,
                f"header byte 1: parameter section at block {param_block} (must follow the "
                "header, block 1)",
            )
        param_start = (param_block - 1) * BLOCK
        fh.seek(param_start)
        phead = fh.read(4)
        if len(phead) < 4:
            raise _refuse(
                where,
                f"truncated: the header puts the parameter section at byte {param_start} "
                f"but the file has {size} bytes",
            )
        n_blocks, processor = phead[2], phead[3]
        if processor == _MIPS:
            raise _refuse(where, "parameter section: MIPS (big-endian) files are not supported")
        if processor not in (_INTEL, _DEC):
            raise _refuse(
                where,
                f"parameter section, byte {param_start + 4}: unknown processor type "
                f"{processor} (84 Intel, 85 DEC, 86 MIPS)",
            )
        if n_blocks < 1:
            raise _refuse(where, "parameter section: it declares 0 blocks")
        param_end = param_start + n_blocks * BLOCK
        if param_end > size:
            raise _refuse(
                where,
                f"truncated: the parameter section declares {n_blocks} block(s) (to byte "
                f"{param_end}) but the file has {size} bytes",
            )
        params = _parse_parameters(where, fh, param_start, param_end)

    n_points, analog_per_frame, first, last = struct.unpack_from("<4H", header, 2)
    scale, rate = _float32(header[12:16], processor), _float32(header[20:24], processor)
    data_block, analog_samples = struct.unpack_from("<2H", header, 16)
    layout = C3DLayout(
        processor=processor,
        n_points=n_points,
        analog_per_frame=analog_per_frame,
        analog_samples=analog_samples,
        first_frame=first,
        last_frame=last,
        n_frames=0,
        scale_factor=scale,
        data_start_block=data_block,
        frame_rate=rate,
        parameters=params,
    )
    if analog_per_frame and (not analog_samples or analog_per_frame % analog_samples):
        raise _refuse(
            where,
            f"header: {analog_per_frame} analog measurements per frame is not a whole "
            f"number of channels at {analog_samples} sample(s) per frame",
        )
    if not math.isfinite(scale):
        raise _refuse(where, f"header words 7-8: scale factor {scale} is not finite")
    if not (math.isfinite(rate) and rate > 0) and (n_points or analog_per_frame):
        raise _refuse(where, f"header words 11-12: frame rate {rate} Hz is not positive")
    # Frames are numbered from 1 (some writers use 0).
    first0, last0 = max(first - 1, 0), max(last - 1, 0)
    if n_points or analog_per_frame:
        if last0 < first0:
            raise _refuse(where, f"header: last frame {last} comes before first frame {first}")
        layout.n_frames = last0 - first0 + 1
    n_channels = analog_per_frame // analog_samples if analog_samples else 0
    _check_counts(where, layout, n_channels)

    frame_bytes = (4 * n_points + analog_per_frame) * layout.word_size
    data_start = (data_block - 1) * BLOCK
    if data_block < param_block + n_blocks:
        raise _refuse(
            where,
            f"header word 9: data section at block {data_block}, inside the header or the "
            f"parameter section (blocks 1 to {param_block + n_blocks - 1})",
        )
    need = layout.n_frames * frame_bytes
    _check_rotations(where, layout, size)
    if layout.n_frames and data_start + need > size:
        kind = "float" if layout.word_size == 4 else "integer"
        raise _refuse(
            where,
            f"truncated: header declares {layout.n_frames} frames of {n_points} point(s) and "
            f"{analog_per_frame} analog measurement(s) as {kind}s ({need} bytes of data "
            f"from byte {data_start}) but the file has {size} bytes",
        )
    return layout


#: Parameters whose first value the data reader uses: numeric, at least one value.
_SCALARS = (
    ("POINT", ("USED", "SCALE", "RATE", "DATA_START", "FRAMES")),
    ("ANALOG", ("USED", "GEN_SCALE", "RATE")),
    ("FORCE_PLATFORM", ("USED",)),
    ("ROTATION", ("USED", "DATA_START", "RATE", "RATIO")),
)
#: Bytes of one stored rotation: a 4 x 4 float32 matrix.
_ROTATION_BYTES = 16 * 4


def _check_counts(where: str, layout: C3DLayout, n_channels: int) -> None:
    """Parameters the data reader indexes by point or channel must have enough values."""
    for group, names in _SCALARS:
        for name in names:
            if (group, name) in layout.parameters and not layout.numbers(group, name):
                raise _refuse(where, f"{group}:{name} has no numeric value")
    frames = layout.numbers("POINT", "FRAMES")
    if frames and layout.last_frame == 0xFFFF and int(frames[0]) > layout.n_frames:
        # More frames than a header word holds: POINT:FRAMES counts them.
        layout.n_frames = int(frames[0])
    elif frames and layout.n_frames and int(frames[0]) > layout.n_frames:
        raise _refuse(
            where,
            f"POINT:FRAMES is {int(frames[0])} but the header declares {layout.n_frames} frames",
        )
    for group, count in (("POINT", layout.n_points), ("ANALOG", n_channels)):
        used = layout.numbers(group, "USED")
        if used and int(used[0]) != count:
            raise _refuse(
                where,
                f"{group}:USED is {int(used[0])} but the header declares {count} "
                f"{'point' if group == 'POINT' else 'analog channel'}(s)",
            )
    if layout.scale_factor >= 0 and layout.n_points:
        if not layout.numbers("POINT", "SCALE"):
            raise _refuse(where, "POINT:SCALE: integer data needs a numeric scale")
    if n_channels:
        for name, least in (("SCALE", n_channels), ("OFFSET", n_channels), ("GEN_SCALE", 1)):
            values = layout.numbers("ANALOG", name)
            if values is None or len(values) < least:
                have = "none" if values is None else f"{len(values)} value(s)"
                raise _refuse(
                    where,
                    f"ANALOG:{name} has {have}, the header declares {n_channels} analog channel(s)",
                )


def _check_rotations(where: str, layout: C3DLayout, size: int) -> None:
    """The optional ROTATION section (4 x 4 matrices after the frames) must be in the file."""
    used = layout.numbers("ROTATION", "USED")
    if not used or used[0] <= 0 or not layout.n_frames:
        return
    start = layout.numbers("ROTATION", "DATA_START")
    ratio = layout.numbers("ROTATION", "RATIO")
    if ratio is None:
        rate = layout.numbers("ROTATION", "RATE")
        ratio = [rate[0] / layout.frame_rate] if rate else None
    if not start or ratio is None or not math.isfinite(ratio[0]):
        raise _refuse(where, "ROTATION: USED without DATA_START and RATIO (or RATE)")
    offset = (int(start[0]) - 1) * BLOCK
    need = layout.n_frames * max(int(ratio[0]), 0) * int(used[0]) * _ROTATION_BYTES
    if offset < BLOCK or offset + need > size:
        raise _refuse(
            where,
            f"truncated: ROTATION declares {int(used[0])} rotation(s) ({need} bytes of data "
            f"from byte {offset}) but the file has {size} bytes",
        )
