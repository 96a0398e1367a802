"""Reading and writing recordings, parameters and results."""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use; one name a line).
_EXPORTS = {
    "as_recording": ".recording",
    "atomic_write_text": ".atomic",
    "FileContents": ".contents",
    "inspect_file": ".contents",
    "MarkerMap": ".projection",
    "project_markers": ".projection",
    "read_any": ".readers",
    "read_c3d": ".c3d",
    "read_json": ".jsonio",
    "read_parameters": ".jsonio",
    "read_recording": ".recording",
    "read_trc": ".trc",
    "Recording": ".recording",
    "RecordingMapping": ".mapping",
    "to_jsonable": ".jsonio",
    "write_csv": ".recording",
    "write_json": ".jsonio",
}

__all__ = [
    "atomic_write_text",
    "FileContents",
    "inspect_file",
    "RecordingMapping",
    "MarkerMap",
    "project_markers",
    "Recording",
    "as_recording",
    "read_any",
    "read_c3d",
    "read_json",
    "read_parameters",
    "read_recording",
    "read_trc",
    "to_jsonable",
    "write_csv",
    "write_json",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
