"""
Figure C of the paper
=====================

Reproduces figure C of Wojnicz & Wittbrodt (2010): the five-part muscle with the paper's
coefficients, pulled by ``P_ext = 30 N`` between 0.1 s and 0.25 s while its three belly
parts contract (``P11 = P12 = P31 = P32 = 5 N``, ``P21 = P22 = 10 N`` from 1e-5 s to
0.4 s). The simulation is exact for piecewise-constant inputs (zero-order hold) on a
1e-5 s grid, so every switching time lies on the grid.
"""

# %%
# Simulate and check the values read off the paper's figure at t = 0.099 s
# (x0 = x1 = 5.45 mm, x2 = 4.82 mm, x3 = 0.63 mm, x4 = 0).
import os
import tempfile

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from myochain import check_admissible, figure_c  # noqa: E402

result = figure_c()
i = int(np.argmin(np.abs(result.t - 0.099)))
for k in range(5):
    print(f"x{k}(0.099 s) = {round(1e3 * result[f'x{k}'][i], 3) + 0.0:+.3f} mm")

# %%
# The displacements, velocities, internal forces and tendon forces, as in the paper.
cp = result.plot(title="Figure C: five-part muscle, paper parameters")  # a control.ControlPlot
out_dir = os.environ.get("MYOCHAIN_EXAMPLES_OUT", tempfile.gettempdir())
path = os.path.join(out_dir, "figure_c.png")
cp.figure.savefig(path, dpi=120)
print(f"saved {path}")

# %%
# The admissible-state check (tendons carry tension only): after the external pull is
# released at 0.25 s, and sharply when the contraction ends at 0.4 s (about -8 N), the
# origin junction is pushed rather than pulled; the check reports each span.
print(check_admissible(result))
plt.show()
