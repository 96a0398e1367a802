"""Reading and writing recordings, parameters and results."""

from .atomic import atomic_write_text
from .c3d import read_c3d
from .jsonio import read_json, read_parameters, to_jsonable, write_json
from .projection import MarkerMap, project_markers
from .readers import read_any
from .recording import Recording, as_recording, read_recording, write_csv
from .trc import read_trc

__all__ = [
    "atomic_write_text",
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
