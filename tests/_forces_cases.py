"""Recordings for the internal-force tests: figure C simulated, with true forces (the
independent reference: the forces the simulation was driven with)."""

import functools

import numpy as np

from myochain import Muscle, MuscleParameters, Recording, figure_c, figure_c_inputs, simulate
from myochain.signals import NODAL_FORCES

NOISE_SD = 2e-5  # 0.02 mm marker noise
#: A muscle of our own (not the paper's), for the tests of what a recording determines.
OWN = MuscleParameters(
    K=[24000, 4500, 2000, 4000, 36000],
    L=[2400, 450, 200, 400, 3600],
    m=[5e-5, 0.01, 0.07, 0.012, 1.5e-4],
)


@functools.lru_cache(maxsize=4)
def figure_c_fine():
    """Figure C at dt = 1e-5 s (exact ZOH; the steps lie on the grid)."""
    return figure_c()


def nrmse(truth, est):
    """RMSE / (max - min) of the true signal, written out here on purpose."""
    truth = np.asarray(truth, float)
    return float(np.sqrt(np.mean((np.asarray(est) - truth) ** 2)) / (truth.max() - truth.min()))


def true_forces(result, step=1):
    """Nodal and element forces the simulation was driven with, on its grid (N)."""
    U = result.u[:, ::step]
    f = result.muscle.nodal_force_matrix @ U
    out = {n: f[i] for i, n in enumerate(NODAL_FORCES)}
    for i, n in enumerate(("P11", "P12", "P21", "P22", "P31", "P32")):
        out[n] = U[1 + i]
    return out


def held_forces(result, step):
    """Nodal forces averaged over each interval of the decimated grid (N): what a model that
    holds the force over an interval (zero-order hold) represents. A force that switches on
    just after a sample is, over that interval, almost entirely on."""
    f = result.muscle.nodal_force_matrix @ result.u
    n = f.shape[1] // step
    means = f[:, : n * step].reshape(f.shape[0], n, step).mean(axis=2)
    out = np.concatenate([means, f[:, n * step :: step]], axis=1)[:, : -(-f.shape[1] // step)]
    return {name: out[i] for i, name in enumerate(NODAL_FORCES)}


def exact_recording(result, step=1, *, derivatives=True):
    """Noise-free recording with exact derivatives (v, a) from the simulation."""
    t = result.t[::step]
    names = ["x0", "x1", "x2", "x3", "x4", "P_ext"]
    if derivatives:
        names += [f"v{k}" for k in range(5)] + [f"a{k}" for k in range(5)]
    return Recording(t, {n: result[n][::step] for n in names})


def noisy_recording(result, seed, step=100, noise_sd=NOISE_SD):
    """Markers with seeded white noise, P_ext exact, decimated by `step`."""
    rng = np.random.default_rng(seed)
    t = result.t[::step]
    cols = {
        f"x{k}": result[f"x{k}"][::step] + noise_sd * rng.standard_normal(t.size) for k in range(5)
    }
    cols["P_ext"] = result["P_ext"][::step]
    return Recording(t, cols)


def unbalanced_simulation(ratio, t):
    """Figure-C inputs with P11 = ratio * P12, simulated on t (ZOH)."""
    inputs = dict(figure_c_inputs())
    p12 = inputs["P12"]
    inputs["P11"] = lambda tt: ratio * p12(tt)
    return simulate(Muscle(), t, inputs)


def _box(a, b):
    return lambda t: 1.0 * ((t >= a) & (t < b))


#: Six unbalanced element forces, each on for a while, and a load pulse (functions of t in
#: s, N): twelve element steps, each of one nodal force, two of them f4's (7 N).
UNBALANCED_STEPS = {
    "P_ext": lambda t: 20 * _box(0.05, 0.25)(t),
    "P11": lambda t: 6 * _box(0.08, 0.35)(t),
    "P12": lambda t: 3 * _box(0.1, 0.4)(t),
    "P21": lambda t: 9 * _box(0.12, 0.45)(t),
    "P22": lambda t: 6 * _box(0.18, 0.33)(t),
    "P31": lambda t: 4 * _box(0.22, 0.47)(t),
    "P32": lambda t: 7 * _box(0.27, 0.42)(t),
}
