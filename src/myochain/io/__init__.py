"""Reading and writing recordings, parameters and results."""

from .atomic import atomic_write_text
from .recording import Recording, read_recording, write_csv

__all__ = ["atomic_write_text", "Recording", "read_recording", "write_csv"]
