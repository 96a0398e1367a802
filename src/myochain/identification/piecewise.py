"""A work-dependent, piecewise-linear muscle built from a table of identified coefficients.

Each part k switches between its lengthening (p = w) and shortening (p = s) coefficients by
the sign of its own length rate ``de_k/dt`` (``e_k = x_{k+1} - x_k``, ``e_4 = -x_4``), with a
hysteresis band ``rate_band`` against chatter: a lengthening part turns to shortening when
``de_k/dt < -rate_band`` and back when ``de_k/dt > +rate_band``. Within a kind of work the
coefficients follow the length range of the muscle, its elongation ``l = -x0`` from the
unloaded state, with a band ``length_band`` at each range boundary.

The coefficients act incrementally, as the tangent stiffness of their range: the spring
force of part k obeys ``ds_k/dt = K_k(mode) de_k/dt``, and the part's tension is
``s_k + L_k(mode) de_k/dt``. Forces stay continuous across a switch (no jumps that would
chatter), and with one set of coefficients the model is eq. 6 exactly. Between switches
``s_k = K_k e_k + c_k`` with constant offsets ``c_k`` (re-based at every switch so that
``s`` is continuous), so the motion is eq. 6 of the mode's coefficients driven by the
inputs and the constant forces ``c``: it is propagated exactly (zero-order hold, 10
states, no marginal modes), and switching instants are located on the exact flow inside
the sampling interval. ``method="radau"`` integrates the same switched system with
:func:`scipy.integrate.solve_ivp` (implicit Radau IIA with event location) as a check.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.optimize

from .._blas import single_thread_blas
from .._plotting import plot_doc
from .._validation import check_choice, check_time_grid
from ..discretization import discretize
from ..errors import IdentificationError, ParameterError, SignalNameError
from ..model import Muscle, as_muscle
from ..parameters import N_PARTS, MuscleParameters
from ..recursion import BlockPropagator
from ..signals import INPUTS
from ..simulation import collect_inputs
from .tables import Estimate, estimates_from_json

__all__ = ["PiecewiseMuscle", "PiecewiseResult", "WORKS"]

#: Kinds of work, in the order of the ``work`` codes of :class:`PiecewiseResult` (0, 1).
WORKS = ("lengthening", "shortening")
_NS = 2 * N_PARTS  # states x0..x4, v0..v4


def _stretch_matrix() -> np.ndarray:
    """``E`` with ``e = E x``: stretches of the five parts from the displacements."""
    E = np.zeros((N_PARTS, N_PARTS))
    for k in range(N_PARTS - 1):
        E[k, k], E[k, k + 1] = -1.0, 1.0
    E[-1, -1] = -1.0
    return E


_E = _stretch_matrix()


@dataclass(frozen=True)
class _Range:
    lower: float
    upper: float
    K: np.ndarray
    L: np.ndarray


@dataclass
class PiecewiseResult:
    """Response of the switched muscle.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times in s.
    x, v : numpy.ndarray
        Displacements (m) and velocities (m/s) of the five masses, (5, N).
    s : numpy.ndarray
        Spring forces of the five parts (N), (5, N).
    work : numpy.ndarray
        Kind of work of each part at each sample (0 lengthening, 1 shortening), (5, N).
    events : list of (float, str)
        Switching instants (s) and what switched.
    method : str
        ``"exact"`` or ``"radau"``.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    s: np.ndarray
    work: np.ndarray
    events: list[tuple[float, str]]
    method: str

    def __getitem__(self, name: str) -> np.ndarray:
        if isinstance(name, str) and len(name) == 2 and name[0] in "xvs" and name[1] in "01234":
            return getattr(self, name[0])[int(name[1])]
        raise SignalNameError(f"unknown signal {name!r}; expected x0..x4, v0..v4 or s0..s4")

    def to_pandas(self):  # noqa: ANN201
        """Columns ``t`` (s), ``x0..x4`` (m), ``v0..v4`` (m/s), ``s0..s4`` (N), ``work0..4``."""
        import pandas as pd

        data: dict[str, Any] = {"t": self.t}
        for prefix in "xvs":
            for k in range(N_PARTS):
                data[f"{prefix}{k}"] = getattr(self, prefix)[k]
        for k in range(N_PARTS):
            data[f"work{k}"] = self.work[k]
        return pd.DataFrame(data)

    @plot_doc(panels="displacements, kinds of work", layout="shape (2, 1)")
    def plot(self, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
        """Displacements (mm) and the kind of work of each part against time (s)."""
        from .._plotting import panels

        p = panels(2, 1, ax=ax, fig=fig, sharex=True, figsize=(8, 5))
        axes = p.flat
        for k in range(N_PARTS):
            axes[0].plot(self.t, 1e3 * self.x[k], label=f"x{k}")
            axes[1].step(self.t, self.work[k] + 0.05 * k, where="post", label=f"part {k}")
        axes[0].set_ylabel("Displacement [mm]")
        axes[1].set_yticks([0, 1], ["lengthening", "shortening"])
        axes[1].set_ylabel("Kind of work")
        axes[1].set_xlabel("Time [s]")
        for a in axes:
            a.grid(True)
            a.legend(loc="upper right", fontsize="small", ncol=5)
        return p.done(title, f"Work-dependent piecewise muscle ({len(self.events)} switches)")


class PiecewiseMuscle:
    """The switched, work- and length-dependent muscle.

    Parameters
    ----------
    masses : array_like of 5
        Masses m0..m4 in kg.
    lengthening, shortening : sequence of Estimate
        Rows of an identification table for each kind of work: each gives the elongation
        range (m) and the coefficients K (N/m), L (N s/m) valid there. A kind without rows
        takes the other kind's.
    rate_band : float
        Hysteresis half-width on the length rate of a part, m/s.
    length_band : float
        Hysteresis half-width on the elongation at range boundaries, m.
    """

    def __init__(
        self,
        masses: object,
        lengthening: Sequence[Estimate],
        shortening: Sequence[Estimate],
        *,
        rate_band: float = 1e-6,
        length_band: float = 1e-6,
    ) -> None:
        from .paper import resolve_masses

        self.m = resolve_masses(masses)
        for name, value in (("rate_band", rate_band), ("length_band", length_band)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be finite and positive, got {value!r}")
        self.rate_band, self.length_band = float(rate_band), float(length_band)
        if not lengthening and not shortening:
            raise IdentificationError("a piecewise muscle needs at least one row of coefficients")
        tables = []
        for rows in (lengthening or shortening, shortening or lengthening):
            ranges = []
            for e in rows:
                MuscleParameters(e.K, e.L, self.m)  # checks: finite and positive
                lo, hi = sorted(e.elongation)
                ranges.append(_Range(lo, hi, np.asarray(e.K, float), np.asarray(e.L, float)))
            ranges.sort(key=lambda r: (r.lower + r.upper) / 2)
            tables.append(ranges)
        self.tables: tuple[list[_Range], list[_Range]] = (tables[0], tables[1])
        #: boundaries between consecutive ranges of each kind, m
        self.boundaries = tuple(
            np.array([(a.upper + b.lower) / 2 for a, b in zip(tb[:-1], tb[1:], strict=True)])
            for tb in self.tables
        )
        self._cache: dict[tuple, Any] = {}
        self._F = Muscle(MuscleParameters(np.ones(5), np.ones(5), self.m)).force_matrix

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_estimates(cls, estimates: Sequence[Estimate], masses: object, **kwargs: Any):
        """From table rows (per step or per work); invalid rows are skipped."""
        rows = [e for e in estimates if e.valid]
        return cls(
            masses,
            [e for e in rows if e.work == "lengthening"],
            [e for e in rows if e.work == "shortening"],
            **kwargs,
        )

    @classmethod
    def from_result(cls, result: Any, **kwargs: Any) -> PiecewiseMuscle:
        """From a :class:`PaperResult` or :class:`GreyboxResult`: its per-step rows, else
        its per-work rows, else its pooled coefficients."""
        rows = list(result.steps) or list(result.works)
        if not rows:
            return cls.from_parameters(result.params, **kwargs)
        return cls.from_estimates(rows, result.params.m, **kwargs)

    @classmethod
    def from_parameters(cls, params: MuscleParameters | Muscle, **kwargs: Any) -> PiecewiseMuscle:
        """From parameters (or a Muscle's): their ``per_step`` (else ``per_work``) table in
        ``extra`` if present (as written by ``myochain identify``), else one set for
        everything."""
        params = as_muscle(params, "params").params
        for key in ("per_step", "per_work"):
            rows = params.extra.get(key)
            if rows:
                return cls.from_estimates(estimates_from_json(rows, source=key), params.m, **kwargs)
        row = Estimate("all", "both", (), (0.0, 0.0), params.K, params.L)
        return cls(params.m, [row], [row], **kwargs)

    # -- the switched system -------------------------------------------------------------
    def coefficients(self, mode: tuple) -> tuple[np.ndarray, np.ndarray]:
        """K (N/m) and L (N s/m) of the five parts in a mode ``(work0..work4, r_w, r_s)``."""
        K, L = np.empty(N_PARTS), np.empty(N_PARTS)
        for k in range(N_PARTS):
            p = mode[k]
            row = self.tables[p][mode[N_PARTS + p]]
            K[k], L[k] = row.K[k], row.L[k]
        return K, L

    def matrices(self, mode: tuple) -> tuple[np.ndarray, np.ndarray]:
        """``A`` (10 x 10) and ``B`` (10 x 12) of the linear system in one mode.

        States ``x0..x4`` (m), ``v0..v4`` (m/s); inputs the seven of eq. 6 (N) and the five
        spring-force offsets ``c0..c4`` (N).
        """
        if mode not in self._cache:
            K, L = self.coefficients(mode)
            mu = Muscle(MuscleParameters(K, L, self.m))
            B = np.zeros((_NS, len(INPUTS) + N_PARTS))
            B[:, : len(INPUTS)] = mu.B
            B[N_PARTS:, len(INPUTS) :] = -np.diag(1.0 / self.m) @ _E.T
            self._cache[mode] = (mu.A, B, K, {})
        A, B = self._cache[mode][:2]
        return A, B

    def _guards(self, mode: tuple) -> list[tuple[np.ndarray, float, tuple]]:
        """Switching functions ``h = g . z + c`` of a mode (switch when h <= 0)."""
        n = N_PARTS
        out = []
        for k in range(n):
            g = np.zeros(_NS)
            g[n:] = _E[k]
            if mode[k] == 0:  # lengthening: switch when de/dt < -band
                out.append((g, self.rate_band, ("work", k)))
            else:
                out.append((-g, self.rate_band, ("work", k)))
        for p in (0, 1):
            r = mode[n + p]
            b = self.boundaries[p]
            g = np.zeros(_NS)
            g[0] = -1.0  # elongation l = -x0
            if r < b.size:
                out.append((-g, b[r] + self.length_band, ("range", p, +1)))
            if r > 0:
                out.append((g, -(b[r - 1] - self.length_band), ("range", p, -1)))
        return out

    def _switch(self, mode: tuple, action: tuple, z: np.ndarray, c: np.ndarray) -> tuple:
        """New mode after ``action`` at state ``z``, and the re-based offsets (N)."""
        new = list(mode)
        if action[0] == "work":
            new[action[1]] = 1 - new[action[1]]
        else:
            new[N_PARTS + action[1]] += action[2]
        new = tuple(new)
        e = _E @ z[:N_PARTS]
        s = self.coefficients(mode)[0] * e + c  # spring forces, continuous
        return new, s - self.coefficients(new)[0] * e

    def _settle_mode(self, mode: tuple, z: np.ndarray, c: np.ndarray, t: float, events: list):
        """Apply every switch whose guard is not positive at ``z`` (a few rounds at most)."""
        for _ in range(4 * N_PARTS):
            for g, h0, action in self._guards(mode):
                if g @ z + h0 <= 0:
                    mode, c = self._switch(mode, action, z, c)
                    events.append((float(t), self._describe(action, mode)))
                    break
            else:
                return mode, c
        raise IdentificationError(f"switching does not settle at t = {t:.6g} s (chatter)")

    @staticmethod
    def _describe(action: tuple, mode: tuple) -> str:
        if action[0] == "work":
            return f"part {action[1]} -> {WORKS[mode[action[1]]]}"
        return f"{WORKS[action[1]]} range -> {mode[N_PARTS + action[1]]}"

    def initial_mode(self, z: np.ndarray, work: str = "lengthening") -> tuple:
        """Mode at a state: every part in ``work``, the range containing ``l = -x0``."""
        p = WORKS.index(check_choice(work, "initial_work", WORKS))
        ell = -z[0]
        r = [int(np.searchsorted(b, ell)) for b in self.boundaries]
        return (p,) * N_PARTS + (r[0], r[1])

    def static_state(self, u: np.ndarray, mode: tuple) -> np.ndarray:
        """Equilibrium state (10) for constant inputs ``u`` (7, N) in ``mode``, from zero."""
        K, _ = self.coefficients(mode)
        x = np.linalg.solve(_E.T @ np.diag(K) @ _E, self._F @ u)
        return np.concatenate([x, np.zeros(N_PARTS)])

    # -- exact propagation ---------------------------------------------------------------
    def _flow(self, mode: tuple, z: np.ndarray, w: np.ndarray, tau: float) -> np.ndarray:
        """State after ``tau`` s from ``z`` with constant inputs and offsets ``w`` (12)."""
        A, B = self.matrices(mode)
        M = np.zeros((_NS + 1, _NS + 1))
        M[:_NS, :_NS] = A * tau
        M[:_NS, _NS] = (B @ w) * tau
        E = scipy.linalg.expm(M)
        return E[:_NS, :_NS] @ z + E[:_NS, _NS]

    def _propagator(self, mode: tuple, dt: float) -> BlockPropagator:
        A, B = self.matrices(mode)
        props = self._cache[mode][3]
        if dt not in props:
            props[dt] = BlockPropagator(discretize(A, B, dt, "zoh"), block=8, chunk=1024)
        return props[dt]

    def _advance(self, mode, z, c, u, t0, dt, events):  # noqa: ANN001, ANN202
        """Advance over one interval of length ``dt`` with events located inside it."""
        tau_done = 0.0
        for _ in range(100):
            rest = dt - tau_done
            w = np.concatenate([u, c])
            grid = np.unique(np.concatenate([rest * np.logspace(-9, 0, 46), [rest]]))
            guards = self._guards(mode)
            Z = np.column_stack([self._flow(mode, z, w, tau) for tau in grid])
            H = np.array([g @ Z + h0 for g, h0, _ in guards])
            hit = np.flatnonzero((H <= 0).any(axis=0))
            if hit.size == 0:
                return Z[:, -1], mode, c
            j = int(hit[0])
            lo = 0.0 if j == 0 else grid[j - 1]
            first = None
            for g, h0, action in guards:

                def h(tau: float, g=g, h0=h0, mode=mode, z=z, w=w) -> float:  # noqa: ANN001
                    return float(g @ self._flow(mode, z, w, tau) + h0)

                if h(grid[j]) > 0:
                    continue
                tau = (
                    grid[j]
                    if h(lo) <= 0
                    else scipy.optimize.brentq(h, lo, grid[j], xtol=1e-16, rtol=1e-14)
                )
                if first is None or tau < first[0]:
                    first = (tau, action)
            tau, action = first
            z = self._flow(mode, z, w, tau)
            tau_done += tau
            mode, c = self._switch(mode, action, z, c)
            events.append((float(t0 + tau_done), self._describe(action, mode)))
            mode, c = self._settle_mode(mode, z, c, t0 + tau_done, events)
            if dt - tau_done <= 1e-15 * dt:
                return z, mode, c
        raise IdentificationError(f"too many switches in one sample after t = {t0:.6g} s (chatter)")

    def simulate(
        self,
        t: object,
        inputs: Mapping[str, Any] | None = None,
        *,
        initial_work: str = "lengthening",
        method: Literal["exact", "radau"] = "exact",
        rtol: float = 1e-9,
    ) -> PiecewiseResult:
        """Simulate the switched muscle for sampled inputs (zero-order hold).

        Parameters
        ----------
        t : array_like, shape (N,)
            Uniform sample times in s.
        inputs : mapping, optional
            Inputs by name as for :func:`myochain.simulation.simulate` (``P_ext``, ``P11``..., N).
        initial_work : {"lengthening", "shortening"}
            Kind of work of every part at ``t[0]``; the muscle starts at the equilibrium of
            the inputs at ``t[0]``.
        method : {"exact", "radau"}
            Exact propagation with located switches, or :func:`scipy.integrate.solve_ivp`
            (Radau, ``rtol``) with the same switching rules (a check; much slower).
        rtol : float
            Relative tolerance of the Radau integration.

        Returns
        -------
        PiecewiseResult
        """
        check_choice(method, "method", ("exact", "radau"))
        t, dt = check_time_grid(t)
        U = collect_inputs(t, inputs)
        z0 = self.static_state(U[:, 0], self.initial_mode(np.zeros(_NS), initial_work))
        mode = self.initial_mode(z0, initial_work)
        z0 = self.static_state(U[:, 0], mode)
        events: list[tuple[float, str]] = []
        run = self._run_exact if method == "exact" else self._run_radau
        with single_thread_blas():
            Z, W, S = run(t, dt, U, z0, mode, events, rtol)
        n = N_PARTS
        return PiecewiseResult(t, Z[:n], Z[n:], S, W, events, method)

    def _record(self, Z, W, S, cols, block, mode, c) -> None:  # noqa: ANN001
        """Store states, kinds of work and spring forces of samples ``cols``."""
        Z[:, cols] = block
        W[:, cols] = np.array(mode[:N_PARTS])[:, None]
        K = self._stiffness(mode)
        S[:, cols] = K[:, None] * (_E @ block[:N_PARTS]) + c[:, None]

    def _stiffness(self, mode: tuple) -> np.ndarray:
        """Stiffness of the parts in a mode (N/m)."""
        self.matrices(mode)
        return self._cache[mode][2]

    def _buffers(self, N: int, z: np.ndarray, mode: tuple):  # noqa: ANN202
        """Output arrays (states, kinds of work, spring forces) holding the first sample,
        and the initial spring-force offsets (zero: the start is an elastic equilibrium)."""
        Z = np.empty((_NS, N))
        S = np.empty((N_PARTS, N))
        W = np.empty((N_PARTS, N), dtype=np.int8)
        c = np.zeros(N_PARTS)
        self._record(Z, W, S, [0], z[:, None], mode, c)
        return Z, W, S, c

    def _run_exact(self, t, dt, U, z, mode, events, rtol):  # noqa: ANN001, ANN202
        N = t.size
        Z, W, S, c = self._buffers(N, z, mode)
        changed = np.ones(N, dtype=bool)
        changed[1:] = np.any(U[:, 1:] != U[:, :-1], axis=0)
        k, fine = 0, True  # fine: check the next interval on a sub-sample grid
        while k < N - 1:
            if fine or changed[k]:
                z, mode, c = self._advance(mode, z, c, U[:, k], t[k], dt, events)
                k += 1
                self._record(Z, W, S, [k], z[:, None], mode, c)
                fine = False
                continue
            stop = min(N, k + 1024)
            nxt = np.flatnonzero(changed[k + 1 : stop])
            if nxt.size:
                stop = k + 1 + int(nxt[0]) + 1  # up to the sample where the input changes
            Uc = np.vstack([U[:, k:stop], np.repeat(c[:, None], stop - k, axis=1)])
            block = self._propagator(mode, dt).run(z, Uc)
            H = np.array([g @ block + h0 for g, h0, _ in self._guards(mode)])
            bad = np.flatnonzero((H[:, 1:] <= 0).any(axis=0))
            j = stop - 1 - k if bad.size == 0 else int(bad[0])
            # without an event keep the block; else stop before the interval holding it
            self._record(Z, W, S, slice(k + 1, k + j + 1), block[:, 1 : j + 1], mode, c)
            k += j
            z = block[:, j].copy()
            fine = bad.size > 0
        return Z, W, S

    def _run_radau(self, t, dt, U, z, mode, events, rtol):  # noqa: ANN001, ANN202
        N = t.size
        Z, W, S, c = self._buffers(N, z, mode)
        change = [0, *list(np.flatnonzero(np.any(U[:, 1:] != U[:, :-1], axis=0)) + 1), N - 1]
        atol = np.full(_NS, 1e-14)
        for a, b in zip(change[:-1], change[1:], strict=True):
            if b <= a:
                continue
            u = U[:, a]
            ta = t[a]
            while True:
                A, B = self.matrices(mode)
                f = B @ np.concatenate([u, c])
                guards = self._guards(mode)

                def make(g: np.ndarray, h0: float):  # noqa: ANN202
                    def ev(_t: float, y: np.ndarray) -> float:
                        return float(g @ y + h0)

                    ev.terminal, ev.direction = True, -1
                    return ev

                idx = np.arange(a + 1, b + 1)
                idx = idx[t[idx] > ta]
                sol = scipy.integrate.solve_ivp(
                    lambda _t, y, A=A, f=f: A @ y + f,
                    (ta, t[b]),
                    z,
                    method="Radau",
                    jac=A,
                    t_eval=t[idx],
                    events=[make(g, h0) for g, h0, _ in guards],
                    rtol=rtol,
                    atol=atol,
                    first_step=1e-10,
                )
                if sol.status < 0:
                    raise IdentificationError(f"Radau failed after t = {ta:.6g} s: {sol.message}")
                got = len(sol.t)
                if got:
                    self._record(Z, W, S, idx[:got], sol.y, mode, c)
                if sol.status == 0:
                    break
                hit = [i for i, te in enumerate(sol.t_events) if te.size]
                i = min(hit, key=lambda i: sol.t_events[i][0])
                ta = float(sol.t_events[i][0])
                z = sol.y_events[i][0]
                mode, c = self._switch(mode, guards[i][2], z, c)
                events.append((float(ta), self._describe(guards[i][2], mode)))
                mode, c = self._settle_mode(mode, z, c, ta, events)
                if ta >= t[b]:
                    break
            z = Z[:, b].copy()
        return Z, W, S
