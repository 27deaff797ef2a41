"""MuJoCo benchmark: steps per second with the Hill muscle plugin vs MuJoCo's native ``<muscle>``.

For each rig (its shipped MJCF, ideal apparatus, its own timestep and integrator) the same
model is built twice: with the Hill muscles (``hillmj.muscle`` plugin actuators) and with
every Hill actuator replaced by a native MuJoCo muscle on the same tendon
(:func:`hillmj.mujoco.native.native_counterpart`). Both run the same number of steps in one
``mj_step(model, data, nstep)`` call at constant stimulation σ = 0.5, so the Python loop is
not in the measurement; the figure is the best of ``REPEATS`` runs of about
``TARGET_SECONDS`` each, the two models' runs alternating. On a shared virtual machine a run
is slowed by whatever else runs on the host, never sped up, so the best of many short runs
(rather than of a few long ones) comes nearest to the undisturbed speed. The ratio Hill/native
is the acceptance figure (50-muscle bank ≥ 0.85, aim ≥ 1.0 on the single-muscle rigs).

A bank of 50 independent muscle units (each a muscle pulling a 0.1 kg mass on its own slide
joint) shows how the cost grows with the number of muscles. Its identical muscles share one
plugin instance, as MuJoCo models share an instance between actuators with the same
configuration; the same bank with one instance per muscle (how a converted model with a
different parameter set per muscle looks) shows MuJoCo's own cost per plugin instance, which
its actuation loops pay once per instance and model evaluation.

Run with ``python benchmarks/run.py bench_mujoco`` on an idle machine.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

import hillmj
from hillmj.mujoco import HillMuscles, make_rig
from hillmj.mujoco.native import native_counterpart

REPEATS = 15
TARGET_SECONDS = 0.15  # length of one timed run


def _calibrate(model, data) -> int:
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=200)
    per_step = (time.perf_counter() - t0) / 200
    return max(1000, int(TARGET_SECONDS / per_step))


def _native_data(model) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for i in range(model.nu):
        if model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE:
            data.ctrl[i] = 0.5
    return data


def _rates(hill_model, hill: HillMuscles, native_model) -> tuple[float, float]:
    """Steps/s of the Hill model and its native counterpart, measured alternately.

    Alternating the timed runs (best of ``REPEATS`` each) makes both numbers see the same
    machine load.
    """
    hill_data = mujoco.MjData(hill_model)
    native_data = _native_data(native_model)
    best = {"hill": np.inf, "native": np.inf}
    hill_data.ctrl[hill.ctrl_adr] = 0.5
    hill.set_equilibrium(hill_data, 0.5)
    n = {"hill": _calibrate(hill_model, hill_data), "native": _calibrate(native_model, native_data)}
    for _ in range(REPEATS):
        for key, model, data in (("hill", hill_model, hill_data), ("native", native_model, native_data)):
            t0 = time.perf_counter()
            mujoco.mj_step(model, data, nstep=n[key])
            best[key] = min(best[key], (time.perf_counter() - t0) / n[key])
    hill.check(hill_data)
    return 1.0 / best["hill"], 1.0 / best["native"]


def bank_xml(n: int, hill: bool, shared: bool = True) -> str:
    """n independent units: a muscle from a fixed site to a 0.1 kg mass hanging on a slide joint.

    The Hill muscles are the plugin's defaults (the piglet soleus with Lambda_start), in one
    shared plugin instance or (``shared=False``) one instance each.
    """
    units, tendons, acts = [], [], []
    for k in range(n):
        x = 0.05 * k
        units.append(
            f'<site name="o{k}" pos="{x} 0 0"/>'
            f'<body name="b{k}" pos="{x} 0 -0.0615"><joint name="j{k}" type="slide" axis="0 0 1"/>'
            f'<geom type="sphere" size="0.005" mass="0.1"/><site name="e{k}"/></body>'
        )
        tendons.append(f'<spatial name="t{k}"><site site="o{k}"/><site site="e{k}"/></spatial>')
        if hill:
            instance = ' instance="piglet"' if shared else ""
            acts.append(
                f'<plugin name="m{k}" plugin="hillmj.muscle"{instance} tendon="t{k}" actdim="2" dyntype="user" '
                'ctrllimited="true" ctrlrange="0 1"/>'
            )
        else:
            acts.append(f'<muscle name="m{k}" tendon="t{k}" force="30" lengthrange="0.0492 0.0738"/>')
    instances = '<instance name="piglet"/>' if shared else ""
    extension = f'<extension><plugin plugin="hillmj.muscle">{instances}</plugin></extension>' if hill else ""
    return (
        f'<mujoco><option timestep="1e-4" integrator="RK4"/>{extension}'
        f"<worldbody>{''.join(units)}</worldbody><tendon>{''.join(tendons)}</tendon>"
        f"<actuator>{''.join(acts)}</actuator></mujoco>"
    )


MYO_MODELS = ("elbow/myoelbow_1dof6muscles.xml", "osl/myolegs_osl.xml")


def _myo_rates(path) -> tuple[float, float]:
    """Steps/s of a MyoSuite model converted by hillmj convert and of the model itself, σ = 0.3."""
    from hillmj.mujoco import conversion

    native = mujoco.MjModel.from_xml_path(str(path))
    hill = conversion(path).spec.compile()
    datas = {}
    for key, model in (("hill", hill), ("native", native)):
        data = mujoco.MjData(model)  # the plugin's rest start puts the Hill muscles at rest
        data.ctrl[:] = 0.3
        mujoco.mj_step(model, data, nstep=200)
        datas[key] = (model, data, _calibrate(model, data))
    best = {"hill": np.inf, "native": np.inf}
    for _ in range(REPEATS):
        for key, (model, data, n) in datas.items():
            t0 = time.perf_counter()
            mujoco.mj_step(model, data, nstep=n)
            best[key] = min(best[key], (time.perf_counter() - t0) / n)
    HillMuscles(hill).check(datas["hill"][1])
    return 1.0 / best["hill"], 1.0 / best["native"]


def run() -> list[str]:
    rows = [
        "### MuJoCo: Hill muscle plugin vs native `<muscle>` (steps per second, one `mj_step(nstep)` call, σ = 0.5)",
        "",
        "| model | integrator, timestep | Hill [steps/s] | native [steps/s] | ratio Hill/native |",
        "|---|---|---|---|---|",
    ]
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    ratios = []
    for name in ("isometric", "lever", "pulley", "antagonist"):
        rig = make_rig(name, None if name == "antagonist" else muscle)
        hill_rate, native_rate = _rates(rig.model, rig.hill, native_counterpart(rig))
        ratios.append(hill_rate / native_rate)
        label = f"{name} rig ({len(rig.muscle_names)} muscle{'s' if len(rig.muscle_names) > 1 else ''})"
        rows.append(
            f"| {label} | {rig.integrator}, {rig.timestep:g} s | {hill_rate:,.0f} | {native_rate:,.0f} | "
            f"{hill_rate / native_rate:.2f} |"
        )
    per_muscle = {}
    for n, shared in ((1, True), (50, True), (50, False)):
        hm = mujoco.MjModel.from_xml_string(bank_xml(n, hill=True, shared=shared))
        nm = mujoco.MjModel.from_xml_string(bank_xml(n, hill=False))
        hill_rate, native_rate = _rates(hm, HillMuscles(hm), nm)
        if shared:
            per_muscle[n] = (hill_rate, native_rate)
        how = "one shared instance" if shared or n == 1 else "one instance per muscle"
        rows.append(
            f"| bank of {n} muscle unit{'s' if n > 1 else ''}, {how} | rk4, 0.0001 s | {hill_rate:,.0f} | "
            f"{native_rate:,.0f} | {hill_rate / native_rate:.2f} |"
        )
    try:
        import myo_sim
    except ImportError:
        myo_sim = None
    if myo_sim is not None:
        from pathlib import Path

        legacy = Path(myo_sim.__file__).parent / "models" / "legacy"
        for rel in MYO_MODELS:
            model = mujoco.MjModel.from_xml_path(str(legacy / rel))
            hill_rate, native_rate = _myo_rates(legacy / rel)
            integrator = mujoco.mjtIntegrator(int(model.opt.integrator)).name.removeprefix("mjINT_").lower()
            rows.append(
                f"| MyoSuite {rel} converted ({model.nu} actuators) | {integrator}, {model.opt.timestep:g} s | "
                f"{hill_rate:,.0f} | {native_rate:,.0f} | {hill_rate / native_rate:.2f} |"
            )
    (h1, n1), (h50, n50) = per_muscle[1], per_muscle[50]
    extra_hill = (1 / h50 - 1 / h1) / 49 * 1e6
    extra_native = (1 / n50 - 1 / n1) / 49 * 1e6
    rows.append("")
    rows.append(
        f"Cost of one more muscle unit per step (RK4: 4 evaluations of the model; shared instance): Hill {extra_hill:.2f} µs, "
        f"native {extra_native:.2f} µs. Smallest rig ratio: {min(ratios):.2f}."
    )
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
