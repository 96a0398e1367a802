"""
Identifying stiffness and damping
=================================

The identification experiment of the paper's section 3 on a simulated muscle: stepwise
lengthening from the minimum to the maximum load and back (six levels of 5 N, 1 s per
step, 1 kHz), markers with 0.02 mm noise. Two methods:

* the paper's, eq. 3 for ``K`` at the steady state ending each step and eq. 4 for ``L`` at
  one instant ``t_m`` of its transient, with the masses given (from imaging in practice);
* the grey-box fit, a maximum-likelihood output-error fit of ``K`` and ``L`` to the raw
  markers through the exact simulation, with standard errors.

From the command line the same is ``myochain identify recording.csv --out params.json
--masses 5e-5,0.01187,0.076,0.01187,1.1e-4 [--method paper|greybox] [--report fig.png]``.
"""

# %%
# The protocol and a simulated recording (the CSV schema of a real one).
import os

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from myochain import Muscle, MuscleParameters  # noqa: E402
from myochain.identification import (  # noqa: E402
    PiecewiseMuscle,
    greybox_identify,
    paper_identify,
    segment_recording,
    simulate_protocol,
    stepwise_protocol,
)

truth = MuscleParameters.paper()
protocol = stepwise_protocol((5, 10, 15, 20, 25, 30), step_duration=1.0, rate=1000.0)
recording = simulate_protocol(Muscle(truth), protocol, noise_sd=2e-5, rng=1)
segmentation = segment_recording(recording)
print(segmentation.to_pandas()[["step", "work", "load_before", "load_after", "settled"]])
segmentation.plot(recording)

# %%
# The paper's method is exact on settled, noise-free steps with exact derivatives
# (here 2 s steps: about 20 time constants L/K).
clean = simulate_protocol(
    Muscle(truth), stepwise_protocol(step_duration=2.0), noise_sd=0.0, derivatives=True
)
paper = paper_identify(clean, truth.m)
print("largest relative error, K:", np.max(np.abs(paper.params.K / truth.K - 1)))
print("largest relative error, L:", np.max(np.abs(paper.params.L / truth.L - 1)))
print(paper.to_pandas()[["label", "work", "elongation_end", "K0", "L0", "t_m"]].head())

# %%
# The grey-box fit on the noisy markers, pooled and per kind of work.
grey = greybox_identify(recording, truth.m, start="quick", per=("work",))
for k in range(5):
    print(
        f"part {k}: K = {grey.params.K[k]:8.1f} +- {grey.K_se[k]:6.1f} N/m (true {truth.K[k]:g}),"
        f" L = {grey.params.L[k]:7.2f} +- {grey.L_se[k]:5.2f} N s/m (true {truth.L[k]:g})"
    )
grey.plot(truth=truth)

# %%
# A work-dependent muscle from the per-work table: each part switches between its
# lengthening and shortening coefficients by the sign of its own length rate.
piecewise = PiecewiseMuscle.from_estimates(grey.works, truth.m)
response = piecewise.simulate(protocol.t, {"P_ext": protocol.P_ext})
print(f"{len(response.events)} switches, the first: {response.events[0]}")
response.plot()
plt.show()
