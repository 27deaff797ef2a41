"""The Chapter 5 sensitivities through a MuJoCo rig, compared with the reference model.

A MuJoCo rig (:mod:`hillmj.mujoco`) runs the same protocols with the Hill muscle as a user
actuator and reports what an experimenter measures: the transducer force. Its sensitivities
are central differences of that force, S_j ≈ (F(λ_j(1+h)) - F(λ_j(1-h)))/(2hλ_j), each
perturbed run starting from its own equilibrium (the rig's set-up computes it, as the
reference does). The rig integrates with a fixed step, so its force is a smooth function of
the parameters between phase changes, and a relative step of 1e-4 resolves it. At a state
event (the load reached, lift-off, the lever landing on its stop) the rig detects the change
on its step grid: a perturbed run changes phase one step earlier or later, and where the
force jumps there (the landing) the difference quotient of those samples is no derivative.
Samples within ``event_guard`` of the nominal run's state events are therefore left out of
the rig's maxima (the reference's forward sensitivities carry the jump exactly).

All perturbed runs of all experiments are independent: they go through
:func:`~hillmj.sensitivity.sweep.run_sweep` (local workers, Dask, resumable).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..params import Muscle
from ..protocols import Protocol
from ..simulate import SimulationError
from .local import Simulator, resolve_parameters
from .sweep import run_sweep
from .tables import SensitivityTable, TableComparison, chapter5_protocols, column_value, default_floor

__all__ = ["mujoco_simulator", "RigResponse", "rig_sensitivity_table", "engine_comparison", "engine_columns"]


def _run_rig(muscle: Muscle, protocol: Protocol, t: np.ndarray, rig: str | None, timestep, integrator) -> np.ndarray:
    from ..mujoco import default_rig_for, make_rig, run

    kwargs = {k: v for k, v in (("timestep", timestep), ("integrator", integrator)) if v is not None}
    r = make_rig(rig or default_rig_for(protocol), muscle, **kwargs)
    return np.asarray(run(r, protocol, t_eval=t).extra["transducer_force_N"], dtype=float)


def mujoco_simulator(
    rig: str | None = None, *, timestep: float | None = None, integrator: str | None = None
) -> Simulator:
    """A :data:`~hillmj.sensitivity.local.Simulator` that runs the protocol on a MuJoCo rig.

    ``F_MTC`` is the rig's transducer force; the rig is the protocol's default
    (:func:`hillmj.mujoco.default_rig_for`) unless named. Only starts from equilibrium.
    """

    def simulate_on_rig(muscle, protocol, t_eval, initial_state):
        if initial_state is not None:
            raise ValueError("a MuJoCo rig starts from the protocol's equilibrium: initial='fixed' is not supported")
        return {"F_MTC": _run_rig(muscle, protocol, np.asarray(t_eval), rig, timestep, integrator)}

    return simulate_on_rig


@dataclass(frozen=True, eq=False)
class RigResponse:
    """Transducer force of one experiment on a rig for parameter rows (picklable for workers).

    A row sets ``names``; a failed run (an invalid muscle state, a MuJoCo warning) gives NaN.
    """

    muscle: Muscle
    names: tuple[str, ...]
    protocol: Protocol
    t: tuple[float, ...]
    rig: str | None = None
    timestep: float | None = None
    integrator: str | None = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        t = np.asarray(self.t)
        out = np.full((x.shape[0], t.size), np.nan)
        for i, row in enumerate(x):
            try:
                out[i] = _run_rig(self.muscle.from_array(row, self.names), self.protocol, t, self.rig, self.timestep,
                                  self.integrator)  # fmt: skip
            except (SimulationError, ValueError, FloatingPointError):
                continue
        return out


def rig_sensitivity_table(
    muscle: Muscle,
    mode: str,
    protocols: Sequence[Protocol] | None = None,
    *,
    parameters: Sequence[str] | None = None,
    rel_step: float = 1e-4,
    rig: str | None = None,
    timestep: float | None = None,
    integrator: str | None = None,
    dt: float = 1e-3,
    floor: float | None = None,
    event_guard: float | None = 2e-3,
    workers: int | None = None,
    scheduler=None,
    store=None,
    progress: bool = False,
) -> SensitivityTable:
    """max_t |S̃_λ(t)| of the rig's transducer force for a protocol set (``engine="mujoco"``).

    The same layout as :func:`~hillmj.sensitivity.tables.sensitivity_table`, so
    :func:`engine_comparison` can put the two side by side. ``dt`` must be a multiple of the
    rig's timestep; ``event_guard`` [s]: see the module notes (None keeps every sample).
    """
    if not (np.isfinite(rel_step) and 0 < rel_step < 0.5):
        raise ValueError(f"rel_step = {rel_step!r} is invalid: expected a relative step in (0, 0.5)")
    protos = tuple(protocols) if protocols is not None else chapter5_protocols(mode)
    if not protos:
        raise ValueError("no protocols given: the table needs at least one experiment")
    names = resolve_parameters(muscle, parameters)
    values = np.array([muscle.get(n) for n in names])
    steps = rel_step * np.abs(values)
    # per experiment: the nominal row, then +h and -h for each parameter
    rows = np.vstack([values] + [values + s * e for j in range(len(names)) for s, e in
                                 ((steps[j], np.eye(len(names))[j]), (-steps[j], np.eye(len(names))[j]))])  # fmt: skip
    fl = default_floor(muscle, mode) if floor is None else float(floor)
    table = np.full((len(names), len(protos)), np.nan)
    times = np.full_like(table, np.nan)
    for k, pr in enumerate(protos):
        t = np.arange(pr.t_span[0], pr.t_span[1] + 0.5 * dt, dt)
        t = t[t <= pr.t_span[1] + 1e-12]
        model = RigResponse(muscle, names, pr, tuple(t), rig, timestep, integrator)
        store_k = None if store is None else f"{store}/{pr.mode}_{k:02d}"
        f = run_sweep(model, rows, chunk_size=2, workers=workers, scheduler=scheduler, store=store_k,
                      progress=progress, description=f"rig {pr.mode} {k + 1}/{len(protos)}")  # fmt: skip
        nominal = f[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (f[1::2] - f[2::2]) / (2 * steps[:, None])  # (n_params, n_t)
            rel = np.abs(s * values[:, None] / nominal[None, :])
        rel[:, np.abs(nominal) <= fl] = np.nan
        if event_guard is not None:
            for t_e in _state_events(muscle, pr, t, rig, timestep, integrator):
                rel[:, np.abs(t - t_e) <= event_guard] = np.nan
        ok = ~np.all(np.isnan(rel), axis=1)
        filled = np.where(np.isnan(rel), -np.inf, rel)
        table[:, k] = np.where(ok, filled.max(axis=1), np.nan)
        times[:, k] = np.where(ok, t[np.argmax(filled, axis=1)], np.nan)
    return SensitivityTable(
        mode=mode,
        columns=tuple(column_value(pr) for pr in protos),
        parameter_names=names,
        values=table,
        argmax_time=times,
        floor=fl,
        method="central_difference",
        initial="equilibrium",
        engine="mujoco",
    )


def _state_events(muscle, protocol, t, rig, timestep, integrator) -> list[float]:
    """Times of the nominal rig run's phase changes that are not scheduled switches."""
    from ..mujoco import default_rig_for, make_rig, run

    kwargs = {k: v for k, v in (("timestep", timestep), ("integrator", integrator)) if v is not None}
    res = run(make_rig(rig or default_rig_for(protocol), muscle, **kwargs), protocol, t_eval=t)
    scheduled = protocol.switch_times()
    return [e.t for e in res.events if not any(abs(e.t - ts) < 1e-9 for ts in scheduled)]


def engine_comparison(reference: SensitivityTable, rig: SensitivityTable, *, rel_tol: float = 0.1) -> TableComparison:
    """The rig's table against the reference model's (cells within ``rel_tol`` agree)."""
    from .tables import compare_tables

    return compare_tables(rig, reference, rel_tol=rel_tol, abs_tol=0.005)


def engine_columns(comparisons: Sequence[TableComparison]) -> dict:
    """One table (CSV columns) of several modes: mode, column, parameter, reference, mujoco, ratio, agreement."""
    cols: dict = {"mode": [], "column": [], "parameter": [], "reference": [], "mujoco": [], "ratio": [],
                  "within_tolerance": []}  # fmt: skip
    for c in comparisons:
        agree = c.agree
        for i, n in enumerate(c.parameter_names):
            for j, col in enumerate(c.columns):
                cols["mode"].append(c.mode)
                cols["column"].append(f"{col:g}")
                cols["parameter"].append(n)
                cols["reference"].append(float(c.reference[i, j]))
                cols["mujoco"].append(float(c.ours[i, j]))
                cols["ratio"].append(float(c.ratio[i, j]))
                cols["within_tolerance"].append(bool(agree[i, j]))
    return {
        k: (np.array(v) if k in ("reference", "mujoco", "ratio", "within_tolerance") else v) for k, v in cols.items()
    }
