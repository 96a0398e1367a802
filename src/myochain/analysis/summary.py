"""A JSON-ready summary of the analysis of one muscle (``myochain analyze``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from .components import as_kernels
from .frequency import dc_gain
from .kernels import ConvolutionKernels, _cjson
from .modal import modes
from .pairs import parse_pairs

__all__ = ["analysis_summary"]


def analysis_summary(
    muscle: Muscle | MuscleParameters,
    pairs: object = None,
    kernels: ConvolutionKernels | None = None,
) -> dict[str, Any]:
    """Poles, modes, DC gains of the pairs and the kernels of eqs. 8-9, as plain data.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    pairs : str or sequence, optional
        Output/input pairs (:func:`~myochain.analysis.pairs.parse_pairs`).
    kernels : ConvolutionKernels, optional
        Kernels already built for ``muscle``.

    Returns
    -------
    dict
        ``poles`` (the ten, ``[re, im]`` in 1/s), ``modes`` (``wn`` rad/s, ``frequency``
        Hz, ``zeta``, ``tau`` s, per pole), ``dc_gain`` (pair label to gain, with
        ``dc_gain_units``), ``kernels`` (:meth:`ConvolutionKernels.to_dict`) and
        ``parameters`` (K, L, m in SI).
    """
    muscle = as_muscle(muscle)
    plist = parse_pairs(pairs)
    ma = modes(muscle)
    gains = dc_gain(muscle, plist)
    kern = kernels if kernels is not None else as_kernels(muscle)
    p = muscle.params
    return {
        "parameters": {"K": p.K.tolist(), "L": p.L.tolist(), "m": p.m.tolist()},
        "poles": _cjson(ma.poles),
        "modes": [
            {
                "wn": float(w),
                "frequency": float(w) / (2 * np.pi),
                "zeta": float(z),
                "tau": float(tau),
            }
            for w, z, tau in zip(ma.wn, ma.zeta, ma.time_constants, strict=True)
        ],
        "dc_gain": gains.as_dict(),
        "dc_gain_units": {q.label: q.unit for q in plist},
        "kernels": kern.to_dict(),
        "units": {"poles": "1/s", "wn": "rad/s", "frequency": "Hz", "tau": "s"},
    }
