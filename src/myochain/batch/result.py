"""Results of a batch run: one :class:`TrialResult` per recording, gathered in a
:class:`BatchResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..errors import SignalNameError

__all__ = ["TrialResult", "BatchResult"]


@dataclass
class TrialResult:
    """What the steps made of one recording.

    Attributes
    ----------
    name : str
        The trial's name (file stem, recording source, or the name given).
    ok : bool
        True if every step ran.
    values : dict
        Results of the steps, keyed ``"<step>.<name>"`` (SI units).
    error : str or None
        ``"<ExceptionType>: <message>"`` of the failure, naming the step that failed.
    traceback : str or None
        The worker's traceback of the failure.
    seconds : float
        Wall time spent on the trial, s.
    source : str or None
        File the recording was read from.
    """

    name: str
    ok: bool
    values: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    traceback: str | None = None
    seconds: float = 0.0
    source: str | None = None


@dataclass
class BatchResult:
    """The trials of :func:`~myochain.batch.process_many`, in the order given.

    Attributes
    ----------
    trials : list of TrialResult
        One per recording.
    steps : list of str
        Names of the steps that were run.
    """

    trials: list[TrialResult]
    steps: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True if every trial succeeded."""
        return all(t.ok for t in self.trials)

    @property
    def failed(self) -> list[str]:
        """Names of the trials that failed."""
        return [t.name for t in self.trials if not t.ok]

    @property
    def succeeded(self) -> list[str]:
        """Names of the trials that succeeded."""
        return [t.name for t in self.trials if t.ok]

    def __len__(self) -> int:
        return len(self.trials)

    def __iter__(self):  # noqa: ANN204
        return iter(self.trials)

    def __getitem__(self, name: str) -> TrialResult:
        for t in self.trials:
            if t.name == name:
                return t
        raise SignalNameError(
            f"no trial named {name!r}; trials are {[t.name for t in self.trials]}"
        )

    def __str__(self) -> str:
        lines = [f"{len(self.trials)} trial(s), {len(self.failed)} failed; steps: {self.steps}"]
        for t in self.trials:
            if not t.ok:
                lines.append(f"  FAILED {t.name}: {t.error}")
        return "\n".join(lines)

    def to_pandas(self):  # noqa: ANN201
        """One row per trial: ``name``, ``ok``, ``error``, ``seconds``, ``source``, then the
        step results (NaN where a trial has no such value)."""
        import pandas as pd

        keys: list[str] = []
        for t in self.trials:
            keys.extend(k for k in t.values if k not in keys)
        rows = [
            {
                "name": t.name,
                "ok": t.ok,
                "error": t.error,
                "seconds": t.seconds,
                "source": t.source,
                **{k: t.values.get(k, float("nan")) for k in keys},
            }
            for t in self.trials
        ]
        return pd.DataFrame(rows, columns=["name", "ok", "error", "seconds", "source", *keys])
