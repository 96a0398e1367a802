"""What a step of a report returns: a :class:`Section`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Section", "diagnostics_of"]


@dataclass
class Section:
    """One part of a report.

    Attributes
    ----------
    title : str
        Heading.
    text : str
        Plain-text summary (printed, and shown preformatted in the report).
    figures : list of str
        PNG file names, relative to the output directory.
    table : list of dict, optional
        Rows of the section's table (same keys in every row).
    captions : dict of str to str
        One sentence per figure (by file name): what it shows and how to read it.
    verdict : str
        One plain line for the summary table (the first line of ``text`` when empty).
    commands : list of str
        Command lines that reproduce the section's numbers.
    warnings : list of str
        Every distinct warning of the step, one plain line each: those its results carry
        (an internal-force estimate's ``warnings``) and those raised while it ran (filled
        in by :func:`~myochain.report.run_steps`).
    diagnostics : dict of str to object
        Diagnostics of the step's results (filled in by
        :func:`~myochain.report.run_steps` from any ``diagnostics`` the results carry).
    seconds : float, optional
        Run time of the step, s.
    """

    title: str
    text: str
    figures: list[str] = field(default_factory=list)
    table: list[dict[str, Any]] | None = None
    captions: dict[str, str] = field(default_factory=dict)
    verdict: str = ""
    commands: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    seconds: float | None = None
    results: list[Any] = field(default_factory=list, repr=False)

    @property
    def headline(self) -> str:
        """The verdict, or the first line of the text."""
        if self.verdict:
            return self.verdict
        lines = self.text.strip().splitlines()
        return lines[0] if lines else ""


def diagnostics_of(result: Any) -> dict[str, Any]:
    """The diagnostics a result carries, whatever their form.

    Parameters
    ----------
    result : object
        A result object with a ``diagnostics`` attribute (a mapping, or an object with
        ``to_dict()`` or public attributes), a ``"diagnostics"`` entry in its
        ``to_dict()`` or its ``extra`` mapping, or a mapping with a ``"diagnostics"``
        key.

    Returns
    -------
    dict
        Name to value; empty when the result carries none.
    """
    if isinstance(result, dict):
        found = result.get("diagnostics")
    else:
        found = getattr(result, "diagnostics", None)
        if found is None and hasattr(result, "extra"):  # parameters read from a JSON file
            found = getattr(result, "extra", {}).get("diagnostics")
        if found is None and callable(getattr(result, "to_dict", None)):
            found = result.to_dict().get("diagnostics")  # e.g. what identify writes
    if found is None:
        return {}
    if callable(found):
        found = found()
    if hasattr(found, "to_dict"):
        found = found.to_dict()
    elif not isinstance(found, dict) and hasattr(found, "__dict__"):
        found = {k: v for k, v in vars(found).items() if not k.startswith("_")}
    return dict(found) if isinstance(found, dict) else {"diagnostics": found}
