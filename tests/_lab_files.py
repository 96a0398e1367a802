"""C3D files as a lab writes them, made with ezc3d's writer from a simulated recording.

The model's displacements x0..x4 (m, positive towards the origin) are placed along a
tilted line of action in 3-D, in mm, relative to an origin marker that moves with the
whole limb; each marker also moves off the line (which the projection must remove). The
force is stored as a voltage (N / 250 N per V), the EMG in mV, and unrelated markers and
channels are added, some with gaps, as in a real trial.
"""

from __future__ import annotations

import json

import ezc3d
import numpy as np

#: Line of action (unit vector, from the insertion towards the origin), file coordinates.
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
#: A direction perpendicular to it (off-axis motion).
OFF_AXIS = np.array([2.0, -1.0, 0.0]) / np.sqrt(5.0)
#: Labels of the markers at x0..x4 and of the origin marker.
LABELS = ("RFA1", "RFA2", "RFA3", "RFA4", "RFA5")
ORIGIN = "RLEL"
#: Distance of each marker from the origin marker along the line at rest, mm.
DISTANCE_MM = (250.0, 200.0, 150.0, 100.0, 50.0)
#: Unrelated markers (a full-body marker set).
OTHERS = tuple(f"M{k:02d}" for k in range(40))
#: N per V of the dynamometer's amplifier.
FORCE_SCALE = 250.0
#: Analog channels: the force (V), three EMG (mV) and an unrelated one (V).
CHANNELS = ("Force.Fz", "EMG.BF", "EMG.VL", "EMG.ST", "Aux")
UNITS = ("V", "mV", "mV", "mV", "V")
#: Analog samples per marker frame.
RATIO = 2
#: The study's mapping (what ``--mapping study.json`` holds).
MAPPING = {
    "description": "five markers on the belly, origin on the lateral epicondyle",
    "markers": {**{f"x{k}": lab for k, lab in enumerate(LABELS)}, "origin": ORIGIN},
    "analog": {"P_ext": "Force.Fz", "emg1": "EMG.BF", "emg2": "EMG.VL", "emg3": "EMG.ST"},
    "scale": {"P_ext": FORCE_SCALE},
}


def marker_positions_mm(t: np.ndarray, x: np.ndarray) -> dict[str, np.ndarray]:
    """3-D trajectories (3, N) in mm of the origin marker and the markers at x0..x4 (m)."""
    origin = np.vstack([120.0 + 5.0 * np.sin(2 * np.pi * 0.7 * t), 80.0 + 3.0 * t, 60.0 - 2.0 * t])
    out = {ORIGIN: origin}
    for k, lab in enumerate(LABELS):
        along = -DISTANCE_MM[k] + 1e3 * x[k]
        off = 2.0 * (k + 1) / 5 * np.sin(2 * np.pi * 1.3 * t)  # 0 at the reference frame
        out[lab] = origin + np.outer(AXIS, along) + np.outer(OFF_AXIS, off)
    return out


def write_c3d(path, t, x, P_ext, emg=None) -> dict:
    """Write a C3D trial; returns what was written (positions in mm, channels).

    Parameters: ``t`` (s, uniform), ``x`` (5, N) displacements in m, ``P_ext`` (N) in N,
    ``emg`` (3, N) in mV or None (zeros).
    """
    n = t.size
    rate = 1.0 / (t[1] - t[0])
    rng = np.random.default_rng(7)
    positions = marker_positions_mm(t, x)
    for j, lab in enumerate(OTHERS):
        positions[lab] = rng.uniform(-400, 400, (3, 1)) + np.outer(
            rng.normal(0, 5, 3), np.sin(2 * np.pi * (0.2 + 0.05 * j) * t)
        )
    labels = [*LABELS, ORIGIN, *OTHERS]
    pts = np.ones((4, len(labels), n))
    residuals = np.zeros((1, len(labels), n))
    for j, lab in enumerate(labels):
        pts[:3, j] = positions[lab]
    gap_nan, gap_invalid = labels.index("M03"), labels.index("M07")
    pts[:3, gap_nan, 5:8] = np.nan  # three frames lost: NaN
    residuals[0, gap_invalid, 10:20] = -1.0  # ten frames marked invalid
    emg = np.zeros((3, n)) if emg is None else np.asarray(emg, dtype=float)
    signals = np.vstack([P_ext / FORCE_SCALE, emg, 0.01 * np.ones(n)])
    analogs = np.repeat(signals, RATIO, axis=1)  # held over each frame (zero-order hold)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c.add_parameter("POINT", "UNITS", ["mm"])
    c["data"]["points"] = pts
    c["data"]["meta_points"] = {
        "residuals": residuals,
        "camera_masks": np.zeros((7, len(labels), n), dtype=bool),
    }
    c["parameters"]["ANALOG"]["RATE"]["value"] = [rate * RATIO]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = CHANNELS
    c["parameters"]["ANALOG"]["UNITS"]["value"] = UNITS
    c["data"]["analogs"] = analogs[None]
    c.write(str(path))
    return {"positions": positions, "labels": labels, "signals": signals}


def write_mapping(path, **changes) -> str:
    """The study's mapping file, with entries replaced by ``changes``."""
    data = {**MAPPING, **changes}
    with open(path, "w") as fh:
        json.dump(data, fh)
    return str(path)


def float32_projection_tolerance(max_coordinate_mm: float) -> float:
    """Largest error (m) of a displacement projected from float32 coordinates.

    Each coordinate is stored to half an ulp of float32 (2**-24 relative to the power of
    two above it); a displacement is a dot product of the unit axis with the difference of
    two positions relative to the origin marker, at the frame and at the reference frame:
    four rounded points, each of error at most half an ulp per coordinate, summed with the
    axis components (|e|_1 <= sqrt(3)).
    """
    half_ulp_mm = 2.0 ** (np.ceil(np.log2(max_coordinate_mm)) - 24)
    return float(4 * half_ulp_mm * np.sqrt(3.0) * 1e-3)


#: Marker noise of the simulated trials, m.
NOISE = 2e-5
#: P_ext is stored as P / 250 N per V in float32: half an ulp, 2**-24 relative, then
#: multiplied back by 250 in double (exact to 1e-16); the mean of a frame's two equal
#: samples is exact.
P_RTOL = 2.0**-24


def displacements(x: np.ndarray, ref: int = 0) -> np.ndarray:
    """What the projection returns: the displacements from the reference frame."""
    return x - x[:, [ref]]


def figure_c_trial(folder) -> dict:
    """Figure C at 1 kHz with 0.02 mm marker noise (seed 2), written as ``trial.c3d`` with
    EMG envelopes of 0.1 mV per N of each part's force, and the study's ``study.json``."""
    from myochain import Muscle, simulate
    from myochain.inputs import figure_c_inputs
    from myochain.signals import POSITIONS

    t = np.arange(501) * 1e-3
    sim = simulate(Muscle(), t, figure_c_inputs())
    rng = np.random.default_rng(2)
    x = np.vstack([sim[n] + rng.normal(0.0, NOISE, t.size) for n in POSITIONS])
    emg = 0.1 * np.vstack([sim["P11"], sim["P21"], sim["P31"]])
    written = write_c3d(folder / "trial.c3d", t, x, sim["P_ext"], emg)
    study = write_mapping(folder / "study.json")
    return {"dir": folder, "c3d": str(folder / "trial.c3d"), "study": study, "t": t, "x": x,
            "P": sim["P_ext"], "emg": emg, **written}  # fmt: skip
