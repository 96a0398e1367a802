"""
Recordings from the lab, and many of them
=========================================

Real markers move in 3-D. This example makes a small synthetic trial the way a motion
capture system would record it (markers in mm, in the lab's coordinates, with the whole
limb drifting), turns it into the model's displacements ``x0..x4`` (projected on the line
of action, positive towards the origin), and then runs the same steps on a folder of
trials, serially and on an executor, as a lab with thousands of trials would.
"""

# %%
# A muscle pulled by a dynamometer, simulated with the paper's coefficients.
import os
import tempfile
from concurrent.futures import ThreadPoolExecutor

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from myochain import Muscle, StepSignal, simulate  # noqa: E402
from myochain.batch import process_many  # noqa: E402
from myochain.io import MarkerMap, Recording, project_markers  # noqa: E402

dt = 1e-3
t = np.arange(401) * dt
truth = simulate(Muscle(), t, {"P_ext": StepSignal.pulse(30.0, 0.05, 0.25)})

# %%
# The same motion as 3-D marker trajectories: the muscle lies along ``e`` in the lab,
# the origin marker sits on the bone, and the whole limb drifts slowly.
e = np.array([0.6, 0.8, 0.0])
origin = np.array([0.10, 1.00, 0.05])  # m
drift = np.outer(t, [0.01, -0.02, 0.005])  # m
rest = [0.20, 0.16, 0.12, 0.08, 0.04]  # distance of each marker from the origin, m
positions = {"ORI": origin + drift}
for k, d in enumerate(rest):
    positions[f"M{k}"] = origin + drift - d * e + np.outer(truth[f"x{k}"], e)

markers = MarkerMap("M0", "M1", "M2", "M3", "M4", origin="ORI")
x, axis = project_markers(positions, markers)
print("line of action:", np.round(axis, 6) + 0.0)
for k in range(5):
    err = np.max(np.abs(x[f"x{k}"] - truth[f"x{k}"]))
    print(f"x{k}: max |projected - simulated| = {err:.1e} m")

# %%
# The projected displacements obey the model's sign convention: under the pull,
# x0 < x1 < ... < x4 < 0.
fig, ax = plt.subplots(figsize=(7, 3.2))
for k in range(5):
    ax.plot(t, 1e3 * x[f"x{k}"], label=f"x{k}")
ax.set_xlabel("Time [s]")
ax.set_ylabel("Displacement [mm]")
ax.set_title("Markers projected on the line of action")
ax.legend(ncol=5, fontsize="small")
ax.grid(True)
fig.tight_layout()

# %%
# A folder of trials (CSV here; TRC and C3D files are read the same way, given the
# marker map), one of them damaged.
folder = tempfile.mkdtemp(prefix="myochain-trials-")
for i, amp in enumerate((10.0, 20.0, 30.0)):
    res = simulate(Muscle(), t, {"P_ext": StepSignal.pulse(amp, 0.05, 0.25)})
    cols = {f"x{k}": res[f"x{k}"] for k in range(5)}
    cols["P_ext"] = res["P_ext"]
    Recording(t, cols, metadata={"amplitude_N": amp}).write_csv(
        os.path.join(folder, f"trial_{i}.csv")
    )
with open(os.path.join(folder, "damaged.csv"), "w") as fh:
    fh.write("t,x0,P_ext\n0.0,0.0,1.0\n0.001,zero,1.0\n")
paths = sorted(os.path.join(folder, f) for f in os.listdir(folder))

# %%
# The same steps serially and on an executor (a process pool or a Dask cluster's
# ``client.get_executor()`` work the same way). The damaged trial is reported by name;
# the others finish.
steps = ["summary", "simulate"]
serial = process_many(paths, steps)
with ThreadPoolExecutor(2) as pool:
    parallel = process_many(paths, steps, pool)
print(serial)
table = serial.to_pandas()
cols = ["name", "ok", "summary.P_ext_max", "summary.x0_min", "simulate.rms_x0"]
print(table[cols].to_string(index=False))
same = table.drop(columns="seconds").equals(parallel.to_pandas().drop(columns="seconds"))
print("serial and executor results identical:", same)
