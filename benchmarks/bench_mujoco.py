"""MuJoCo benchmark: steps per second with the Hill muscle plugin vs MuJoCo's native ``<muscle>``.

For each rig (its shipped MJCF, ideal apparatus, its own timestep and integrator) the same
model is built twice: with the Hill muscles (``hillmj.muscle`` plugin actuators) and with
every Hill actuator replaced by a native MuJoCo muscle on the same tendon
(:func:`hillmj.mujoco.native.native_counterpart`). Both run at constant stimulation σ = 0.5 in
``mj_step(model, data, nstep)`` calls, so the Python loop is not in the measurement.

How the ratio is measured: ``PAIRS`` pairs of short slices (about ``SLICE_SECONDS`` each, the
two models in random order within a pair), and the ratio Hill/native of each pair; the figure is
the median of those ratios, with their quartiles. On this shared virtual machine the speed of
the host drifts by tens of percent within seconds (the native bank ran at 9,000 steps/s in one
row and 12,800 in the next of one earlier run), so two long runs, or the best of several runs
of each model taken separately, compare the two models at different machine speeds; adjacent
short slices see nearly the same machine, and the median over many pairs discards the pairs a
burst of load hit. The steps/s columns are the medians of the slices. The ratio Hill/native is
the acceptance figure (50-muscle bank ≥ 0.85, aim ≥ 1.0 on the single-muscle rigs).

A bank of 50 independent muscle units (each a muscle pulling a 0.1 kg mass on its own slide
joint) shows how the cost grows with the number of muscles. Its identical muscles share one
plugin instance, as MuJoCo models share an instance between actuators with the same
configuration; the same bank with one instance per muscle shows MuJoCo's own cost per plugin
instance, which its actuation loops pay once per instance and model evaluation. The converted
bank is the path a converted model takes: 50 native MuJoCo muscles with different parameters
each (:func:`native_bank_xml`), turned into Hill muscles by ``hillmj convert``
(:func:`hillmj.mujoco.conversion`), against that native bank. The MyoSuite rows are
``hillmj convert``'s models against their sources, at the model's own timestep.

The cost per simulated second at equal accuracy (the Hill model at the timestep its accuracy
needs against the native one at its own) is a measure of the timestep study, not of this
benchmark; its column is left for it.

Run with ``python benchmarks/run.py bench_mujoco`` on an idle machine.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

import hillmj
from hillmj.mujoco import HillMuscles, make_rig
from hillmj.mujoco.native import native_counterpart

PAIRS = 200  # timed pairs of slices per row
SLICE_SECONDS = 0.02  # length of one slice


def _calibrate(model, data) -> int:
    """Steps of about SLICE_SECONDS (after 200 steps that also warm the caches)."""
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=200)
    per_step = (time.perf_counter() - t0) / 200
    return max(50, int(SLICE_SECONDS / per_step))


def _native_data(model) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for i in range(model.nu):
        if model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE:
            data.ctrl[i] = 0.5
    return data


def _paired(hill_model, hill_data, native_model, native_data) -> dict:
    """Median steps/s of each model and the quartiles of the pairwise ratio Hill/native."""
    n = {"hill": _calibrate(hill_model, hill_data), "native": _calibrate(native_model, native_data)}
    runs = {"hill": (hill_model, hill_data), "native": (native_model, native_data)}
    per_step = {"hill": [], "native": []}
    order = np.random.default_rng(0).random(PAIRS) < 0.5
    for hill_first in order:
        for key in ("hill", "native") if hill_first else ("native", "hill"):
            model, data = runs[key]
            t0 = time.perf_counter()
            mujoco.mj_step(model, data, nstep=n[key])
            per_step[key].append((time.perf_counter() - t0) / n[key])
    hill, native = np.array(per_step["hill"]), np.array(per_step["native"])
    q25, q50, q75 = np.quantile(native / hill, [0.25, 0.5, 0.75])
    return {"hill": 1.0 / np.median(hill), "native": 1.0 / np.median(native), "ratio": q50, "q25": q25, "q75": q75}


def _rates(hill_model, hill: HillMuscles, native_model) -> dict:
    """:func:`_paired` for a Hill model started at its equilibrium at σ = 0.5 and its native counterpart."""
    hill_data = mujoco.MjData(hill_model)
    native_data = _native_data(native_model)
    hill_data.ctrl[hill.ctrl_adr] = 0.5
    hill.set_equilibrium(hill_data, 0.5)
    out = _paired(hill_model, hill_data, native_model, native_data)
    hill.check(hill_data)
    return out


def _row(label: str, how: str, r: dict) -> str:
    return (
        f"| {label} | {how} | {r['hill']:,.0f} | {r['native']:,.0f} | {r['ratio']:.2f} "
        f"({r['q25']:.2f}-{r['q75']:.2f}) | - |"
    )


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


def native_bank_xml(n: int) -> str:
    """n units as :func:`bank_xml`'s, each with a native MuJoCo muscle of its own parameters (force,
    length range, operating range, force-length and force-velocity shape, time constants), all
    valid for ``hillmj convert``'s mapping (a tendon of positive length beside the fibre)."""
    rng = np.random.default_rng(50)
    muscles = []
    for k in range(n):
        lo = rng.uniform(0.054, 0.058)
        hi = lo + rng.uniform(0.007, 0.010)
        r0, r1 = rng.uniform(0.70, 0.80), rng.uniform(1.00, 1.10)
        muscles.append(
            f'<muscle name="m{k}" tendon="t{k}" force="{rng.uniform(20.0, 60.0):.6g}" lengthrange="{lo:.6g} {hi:.6g}" '
            f'range="{r0:.6g} {r1:.6g}" lmin="{rng.uniform(0.45, 0.55):.6g}" lmax="{rng.uniform(1.5, 1.7):.6g}" '
            f'vmax="{rng.uniform(1.2, 1.8):.6g}" fpmax="{rng.uniform(1.1, 1.4):.6g}" fvmax="{rng.uniform(1.2, 1.6):.6g}" '
            f'timeconst="{rng.uniform(0.008, 0.012):.6g} {rng.uniform(0.035, 0.045):.6g}"/>'
        )
    xml = bank_xml(n, hill=False)
    head, tail = xml.split("<actuator>")
    return f"{head}<actuator>{''.join(muscles)}</actuator></mujoco>"


def converted_bank(n: int) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """(the Hill model ``hillmj convert`` makes of :func:`native_bank_xml`, the native model)."""
    from hillmj.mujoco import conversion

    native = mujoco.MjModel.from_xml_string(native_bank_xml(n))
    return conversion(mujoco.MjSpec.from_string(native_bank_xml(n))).spec.compile(), native


MYO_MODELS = ("elbow/myoelbow_1dof6muscles.xml", "osl/myolegs_osl.xml")


def _myo_rates(path) -> dict:
    """:func:`_paired` for a MyoSuite model converted by hillmj convert and the model itself, σ = 0.3."""
    from hillmj.mujoco import conversion

    native = mujoco.MjModel.from_xml_path(str(path))
    hill = conversion(path).spec.compile()
    datas = {}
    for key, model in (("hill", hill), ("native", native)):
        data = mujoco.MjData(model)  # the plugin's rest start puts the Hill muscles at rest
        data.ctrl[:] = 0.3
        datas[key] = data
    out = _paired(hill, datas["hill"], native, datas["native"])
    HillMuscles(hill).check(datas["hill"])
    return out


def run() -> list[str]:
    rows = [
        "### MuJoCo: Hill muscle plugin vs native `<muscle>` (steps per second in `mj_step(nstep)` calls, σ = 0.5)",
        "",
        f"Ratio: median (quartiles) of the ratio Hill/native over {PAIRS} adjacent pairs of "
        f"{SLICE_SECONDS:g} s slices; steps/s: the medians of the slices.",
        "",
        "| model | integrator, timestep | Hill [steps/s] | native [steps/s] | steps/s ratio Hill/native at the "
        "model's own step | cost per simulated second at equal accuracy |",
        "|---|---|---|---|---|---|",
    ]
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    ratios = []
    for name in ("isometric", "lever", "pulley", "antagonist"):
        rig = make_rig(name, None if name == "antagonist" else muscle)
        r = _rates(rig.model, rig.hill, native_counterpart(rig))
        ratios.append(r["ratio"])
        label = f"{name} rig ({len(rig.muscle_names)} muscle{'s' if len(rig.muscle_names) > 1 else ''})"
        rows.append(_row(label, f"{rig.integrator}, {rig.timestep:g} s", r))
    per_muscle = {}
    for n, shared in ((1, True), (50, True), (50, False)):
        hm = mujoco.MjModel.from_xml_string(bank_xml(n, hill=True, shared=shared))
        nm = mujoco.MjModel.from_xml_string(bank_xml(n, hill=False))
        r = _rates(hm, HillMuscles(hm), nm)
        if shared:
            per_muscle[n] = r
        how = "one shared instance" if shared or n == 1 else "one instance per muscle"
        rows.append(_row(f"bank of {n} muscle unit{'s' if n > 1 else ''}, {how}", "rk4, 0.0001 s", r))
    hm, nm = converted_bank(50)
    instances = len(set(hm.actuator_plugin.tolist()))
    r = _rates(hm, HillMuscles(hm), nm)
    rows.append(
        _row(
            f"bank of 50 muscle units converted by hillmj convert (50 parameter sets, {instances} plugin "
            f"instance{'s' if instances > 1 else ''})",
            "rk4, 0.0001 s",
            r,
        )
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
            integrator = mujoco.mjtIntegrator(int(model.opt.integrator)).name.removeprefix("mjINT_").lower()
            rows.append(
                _row(
                    f"MyoSuite {rel} converted ({model.nu} actuators)",
                    f"{integrator}, {model.opt.timestep:g} s",
                    _myo_rates(legacy / rel),
                )
            )
    one, fifty = per_muscle[1], per_muscle[50]
    extra_hill = (1 / fifty["hill"] - 1 / one["hill"]) / 49 * 1e6
    extra_native = (1 / fifty["native"] - 1 / one["native"]) / 49 * 1e6
    rows.append("")
    rows.append(
        f"Cost of one more muscle unit per step (RK4: 4 evaluations of the model; shared instance): Hill {extra_hill:.2f} µs, "
        f"native {extra_native:.2f} µs. Smallest rig ratio: {min(ratios):.2f}."
    )
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
