"""Report step "recording": the recording as read (markers, load, EMG, gaps, time stamps)."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from ..signals import POSITIONS
from .context import ReportContext
from .document import Section
from .figures import finish_panels

__all__ = ["recording_section", "missing_spans"]

#: Metadata keys of the readers that say something the user must know about the file.
_NOTES = {
    "time": "time stamps",
    "truncated": "truncated",
    "point_units": "marker unit",
    "point_units_assumed": "marker unit assumed (the file names none)",
    "derivatives": "derivative columns",
}


def missing_spans(values: np.ndarray) -> list[tuple[int, int]]:
    """Runs of missing samples.

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
        A signal; NaN marks a missing sample.

    Returns
    -------
    list of (int, int)
        ``(first, last + 1)`` index pairs, in order.
    """
    bad = np.isnan(values).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], bad, [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _labels(rec: Any) -> list[str]:
    text = rec.metadata.get("markers")
    if not text:
        return []
    try:
        labels = json.loads(text) if isinstance(text, str) else list(text)
    except ValueError:  # TRC: comma-separated
        return [v.strip() for v in str(text).split(",") if v.strip()]
    return [str(v) for v in labels]


def recording_section(ctx: ReportContext) -> Section:
    """What was read: channels, rate, gaps in the markers, the readers' notes.

    Parameters
    ----------
    ctx : ReportContext
        With the recording; a CSV copy is written as ``ctx.recording_file`` in the output
        folder (the commands of the report read it).

    Returns
    -------
    Section
        A table per channel (unit, range, missing samples, longest gap) and a figure of
        the markers (mm), the load (N) and the EMG (V).
    """
    import matplotlib.pyplot as plt

    rec = ctx.recording
    t = rec.t
    dt = np.diff(t)
    rate = 1.0 / float(np.median(dt)) if t.size > 1 else float("nan")
    jitter = float(np.max(np.abs(dt - np.median(dt)))) if t.size > 1 else 0.0
    markers = [n for n in POSITIONS if n in rec]
    emg = sorted(k for k in rec.keys() if k.startswith("emg"))
    rows: list[dict[str, Any]] = []
    gap_lines = []
    for name in [*markers, *(["P_ext"] if "P_ext" in rec else []), *emg]:
        v = np.asarray(rec[name], dtype=float)
        scale, unit = (1e3, "mm") if name in POSITIONS else (1.0, "N" if name == "P_ext" else "V")
        spans = missing_spans(v)
        longest = max((b - a for a, b in spans), default=0)
        finite = v[np.isfinite(v)]
        rows.append(
            {
                "channel": name,
                "unit": unit,
                "min": float(scale * finite.min()) if finite.size else float("nan"),
                "max": float(scale * finite.max()) if finite.size else float("nan"),
                "missing samples": int(np.isnan(v).sum()),
                "gaps": len(spans),
                "longest gap [ms]": round(1e3 * longest / rate, 3) if longest else 0.0,
            }
        )
        if spans:
            gap_lines.append(
                f"{name}: {len(spans)} gap(s), {int(np.isnan(v).sum())} missing samples, "
                f"longest {1e3 * longest / rate:.3g} ms from t = {t[spans[0][0]]:.4g} s"
            )
    lines = [
        f"Source: {rec.source or rec.metadata.get('source', 'in memory')}",
        f"{t.size} samples, {rate:.6g} Hz, {t[-1] - t[0]:.4g} s; columns: {len(rec.keys())}.",
        f"Markers of the model: {', '.join(markers) or 'none'}; load P_ext: "
        f"{'yes' if 'P_ext' in rec else 'no'}; EMG: {', '.join(emg) or 'none'}.",
    ]
    labels = _labels(rec)
    if labels:
        lines.append(f"Marker labels in the file: {', '.join(labels)}.")
    if "marker_map" in rec.metadata:
        lines.append(f"Marker map: {rec.metadata['marker_map']}.")
    if "line_of_action" in rec.metadata:
        lines.append(f"Line of action (unit vector, file axes): {rec.metadata['line_of_action']}.")
    if jitter > 1e-9 * max(1.0, abs(t[-1])):
        lines.append(f"Time stamps deviate from a uniform grid by up to {jitter:.3g} s.")
    for key, what in _NOTES.items():
        if key in rec.metadata:
            lines.append(f"{what}: {rec.metadata[key]}")
    lines.extend(gap_lines or ["No missing marker samples."])

    path = os.path.join(ctx.out_dir, ctx.recording_file)
    rec.write_csv(path)
    n_panels = 1 + ("P_ext" in rec) + bool(emg)
    fig, axes = plt.subplots(n_panels, 1, sharex=True, figsize=(9, 2.6 * n_panels + 0.6))
    axes = np.atleast_1d(axes)
    ax = axes[0]
    for name in markers:
        ax.plot(t, 1e3 * rec[name], lw=0.8, label=name)
        for a, b in missing_spans(rec[name]):
            ax.axvspan(t[a], t[min(b, t.size - 1)], color="0.85", lw=0)
    ax.set_ylabel("Displacement [mm]")
    ax.legend()
    k = 1
    if "P_ext" in rec:
        axes[k].plot(t, rec["P_ext"], color="k", lw=0.8, label="P_ext")
        axes[k].set_ylabel("Load P_ext [N]")
        axes[k].legend()
        k += 1
    if emg:
        for name in emg:
            axes[k].plot(t, rec[name], lw=0.5, label=name)
        axes[k].set_ylabel("EMG [V]")
        axes[k].legend()
    finish_panels(fig, axes, "The recording as read")
    shown = ["marker displacements x0..x4 in mm (grey where a marker is missing)"]
    if "P_ext" in rec:
        shown.append("the external load in N")
    if emg:
        shown.append("the EMG in V")
    name = ctx.savefig(
        fig,
        "recording.png",
        f"The recording as read: {', '.join(shown[:-1])}"
        + (f" and {shown[-1]}" if len(shown) > 1 else shown[0])
        + ", against time in s.",
    )
    return Section(
        "The recording as read",
        "\n".join(lines),
        [name],
        rows,
        verdict=f"{t.size} samples at {rate:.6g} Hz; "
        + (f"{len(gap_lines)} marker(s) with gaps" if gap_lines else "no missing marker samples"),
        commands=[f"# the recording as read, in CSV: {ctx.recording_file}"],
    )
