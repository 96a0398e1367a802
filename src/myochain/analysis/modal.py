"""Poles, natural frequencies and damping ratios of the muscle's modes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._plotting import plot_doc
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters

__all__ = ["ModalAnalysis", "modes"]


@dataclass(frozen=True)
class ModalAnalysis:
    """The ten poles of the muscle (eq. 6) and what they mean.

    Attributes
    ----------
    poles : numpy.ndarray of complex, shape (10,)
        Eigenvalues of ``A`` in 1/s, fastest first.
    wn : numpy.ndarray, shape (10,)
        Natural frequencies ``|s|`` in rad/s.
    zeta : numpy.ndarray, shape (10,)
        Damping ratios ``-Re(s)/|s|`` (1 for a real pole).
    """

    poles: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray

    @property
    def time_constants(self) -> np.ndarray:
        """Decay times ``-1/Re(s)`` in s."""
        return -1.0 / self.poles.real

    @property
    def frequency_hz(self) -> np.ndarray:
        """Natural frequencies in Hz."""
        return self.wn / (2 * np.pi)

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with one row per pole: real and imaginary part (1/s), wn (rad/s), zeta, tau (s)."""
        import pandas as pd

        return pd.DataFrame(
            {
                "real [1/s]": self.poles.real,
                "imag [1/s]": self.poles.imag,
                "wn [rad/s]": self.wn,
                "zeta": self.zeta,
                "tau [s]": self.time_constants,
            }
        )

    def __str__(self) -> str:
        lines = [f"{'pole [1/s]':>30}  {'wn [rad/s]':>11}  {'zeta':>7}  {'tau [s]':>10}"]
        for s, w, z in zip(self.poles, self.wn, self.zeta, strict=True):
            lines.append(
                f"{s.real:>14.6g} {s.imag:+14.6g}j  {w:11.5g}  {z:7.4f}  {-1 / s.real:10.4g}"
            )
        return "\n".join(lines)

    @plot_doc(panels="one", layout="shape (1, 1)")
    def plot(self, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
        """Pole map on a symmetric-log real axis (the poles span 10 to 6e7 1/s)."""
        from .plots import pole_map

        return pole_map(self.poles, title=title, ax=ax, fig=fig)


def modes(muscle: Muscle | MuscleParameters) -> ModalAnalysis:
    """Modal analysis of the muscle: poles, natural frequencies and damping ratios.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The muscle whose poles (eigenvalues of its state matrix) are analysed.

    Returns
    -------
    ModalAnalysis

    Notes
    -----
    The poles are the eigenvalues of ``A`` (``muscle.poles``), i.e. the roots of
    ``det(M s^2 + Lmat s + Kmat) = 0`` of eq. 6, never those of a characteristic
    polynomial: for the paper's parameters the slow poles cluster at ``-K/L = -10`` 1/s
    within about 0.015 and polynomial roots lose those digits (the documentation's numerical notes).
    """
    muscle = as_muscle(muscle)
    poles = np.array(muscle.poles, dtype=complex)
    # Clean round-off imaginary parts of real poles so that wn and zeta read as such.
    poles = np.where(np.abs(poles.imag) <= 1e-12 * np.abs(poles), poles.real + 0j, poles)
    wn = np.abs(poles)
    zeta = -poles.real / wn
    for a in (poles, wn, zeta):
        a.setflags(write=False)
    return ModalAnalysis(poles, wn, zeta)
