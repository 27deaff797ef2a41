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
``hillmj convert``'s models against their sources, at the model's own timestep (the legacy
elbow, finger and myolegs_osl, and the hand myo-sim composes, ``myohand_r``).

The cost per simulated second at equal accuracy (the last column, MyoSuite rows; the rows
without a MuJoCo model of their own to match have "-") is the wall time one simulated second
costs, (1 / step) / (steps/s at that step), of the converted model at the step its accuracy
needs over that of the source with MuJoCo's muscles at the model's own step h
(:func:`equal_accuracy`). Accuracy is :func:`hillmj.mujoco.compare_timesteps`'s (1 s of seeded
random piecewise-constant σ, a run at the step against one at a twentieth of it): the force
variation ratio, its median over the muscles and its largest, and the largest hinge-angle
difference. The rule: MuJoCo's muscles are measured at h against h/20; the Hill step h_H is the
largest of h, h/2, h/4, ... h/2**HALVINGS at which the converted model (``hillmj convert``'s
default choices, its integrator included), against its own run at h_H/20, has
median ratio <= max(MuJoCo's median, 1.5), largest ratio <= max(MuJoCo's largest, 3) (the
issue's bars), largest angle difference <= MuJoCo's, every state finite, no MuJoCo warning and
no invalid plugin state. The steps/s of both at their steps are measured by the paired slices
above (the Hill model set to h_H), so the cost ratio is (h / h_H) / (the pairs' median ratio of
steps/s Hill/native). If no step down to h/2**HALVINGS passes, the cost is given at the finest
with ">=". A fresh-process check (:func:`fresh_process_check`) writes the finger with the
``hillmj convert`` command, loads the file with plain MuJoCo in a subprocess and measures its
variation there, beside the in-memory conversion's figures.

Run with ``python benchmarks/run.py bench_mujoco`` on an idle machine.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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


def _row(label: str, how: str, r: dict, cost: str = "-") -> str:
    return (
        f"| {label} | {how} | {r['hill']:,.0f} | {r['native']:,.0f} | {r['ratio']:.2f} "
        f"({r['q25']:.2f}-{r['q75']:.2f}) | {cost} |"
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


MYO_MODELS = ("elbow/myoelbow_1dof6muscles.xml", "finger/myofinger_v0.xml", "osl/myolegs_osl.xml", "myohand_r")
HALVINGS = 4  # the Hill step is sought down to h / 2**HALVINGS
BARS = (1.5, 3.0)  # the bars on the median and the largest force variation ratio


def _source(name: str):
    """A MyoSuite model: a legacy model's path, or the MjSpec myo-sim composes (``"myohand_r"``)."""
    from bench_myo_timestep import source

    return source(name)


def _compile_native(src) -> mujoco.MjModel:
    return src.copy().compile() if isinstance(src, mujoco.MjSpec) else mujoco.MjModel.from_xml_path(str(src))


def _convert(src) -> mujoco.MjModel:
    from hillmj.mujoco import conversion

    return conversion(src.copy() if isinstance(src, mujoco.MjSpec) else src).spec.compile()


def _myo_rates(path, timestep: float | None = None) -> dict:
    """:func:`_paired` for a MyoSuite model converted by hillmj convert (at ``timestep``, default its
    own) and the model itself at its own step, σ = 0.3."""

    native = _compile_native(path)
    hill = _convert(path)
    if timestep is not None:
        hill.opt.timestep = timestep
    datas = {}
    for key, model in (("hill", hill), ("native", native)):
        data = mujoco.MjData(model)  # the plugin's rest start puts the Hill muscles at rest
        data.ctrl[:] = 0.3
        datas[key] = data
    out = _paired(hill, datas["hill"], native, datas["native"])
    HillMuscles(hill).check(datas["hill"])
    return out


def _healthy(r) -> bool:
    return r.finite and not r.warnings and not r.invalid


def _accuracy_cells(r) -> str:
    return f"{r.median_ratio:.2f} / {r.worst_ratio:.2f} | {r.angle_difference:.1f}"


def equal_accuracy(path) -> dict:
    """The step at which the converted model is as accurate as MuJoCo's muscles at the model's own
    step h, by the rule of the module's docstring: MuJoCo's comparison at h (``native``), the Hill
    step ``h_hill`` (None if none down to h / 2**HALVINGS passes), the comparison at it (or at the
    finest tried) and the steps tried."""
    from hillmj.mujoco import compare_timesteps

    native_model = _compile_native(path)
    h = float(native_model.opt.timestep)
    native = compare_timesteps(native_model)
    bar_median, bar_worst = max(native.median_ratio, BARS[0]), max(native.worst_ratio, BARS[1])
    hill_model = _convert(path)
    tried = []
    for k in range(HALVINGS + 1):
        r = compare_timesteps(hill_model, timestep=h / 2**k)
        tried.append(r)
        if (_healthy(r) and r.median_ratio <= bar_median and r.worst_ratio <= bar_worst
                and r.angle_difference <= native.angle_difference):  # fmt: skip
            return {"native": native, "hill": r, "h_hill": r.timestep, "tried": tried, "hill_model": hill_model}
    return {"native": native, "hill": tried[-1], "h_hill": None, "tried": tried, "hill_model": hill_model}


_FRESH = """
import json, sys
import mujoco
model = mujoco.MjModel.from_xml_path(sys.argv[1])  # plain MuJoCo: the file as a user gets it
from hillmj.mujoco import compare_timesteps
r = compare_timesteps(model)
print(json.dumps({"median": r.median_ratio, "worst": r.worst_ratio, "angle": r.angle_difference,
                  "healthy": bool(r.finite and not r.warnings and not r.invalid)}))
"""


def fresh_process_check(path) -> dict:
    """``hillmj convert`` ``path`` into a temporary directory, load the file with plain MuJoCo in a
    fresh process and run :func:`hillmj.mujoco.compare_timesteps` on it at the model's step there."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "converted.xml"
        subprocess.run([sys.executable, "-m", "hillmj", "convert", str(path), "--out", str(out)],
                       check=True, capture_output=True, text=True, cwd=tmp)  # fmt: skip
        done = subprocess.run([sys.executable, "-c", _FRESH, str(out)], check=True, capture_output=True,
                              text=True, cwd=tmp)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def _cost_rows(found: dict) -> list[str]:
    rows = [
        "",
        "Cost per simulated second at equal accuracy (rule: the module's docstring; variation ratio median / largest, "
        "largest angle difference [deg], each against the run's own step / 20):",
        "",
        "| model | MuJoCo's muscles at h: integrator, h | variation | angle | Hill: integrator, h_H | variation | angle "
        "| Hill [steps/s] at h_H | native [steps/s] at h | cost [ms wall per s simulated] Hill / native | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for rel, (acc, rates, cost) in found.items():
        n, hm = acc["native"], acc["hill_model"]
        ni = mujoco.mjtIntegrator(int(acc["native_model"].opt.integrator)).name
        hi = mujoco.mjtIntegrator(int(hm.opt.integrator)).name
        h_h = acc["hill"].timestep
        ge = "" if acc["h_hill"] is not None else ">= "
        rows.append(
            f"| {rel} | {ni.removeprefix('mjINT_').lower()}, {n.timestep * 1e3:g} ms | {_accuracy_cells(n)} "
            f"| {hi.removeprefix('mjINT_').lower()}, {ge}{h_h * 1e3:g} ms"
            f"{'' if acc['h_hill'] is not None else ' (none passed)'} | {_accuracy_cells(acc['hill'])} "
            f"| {rates['hill']:,.0f} | {rates['native']:,.0f} | {1e3 / h_h / rates['hill']:.3g} / "
            f"{1e3 / n.timestep / rates['native']:.3g} | {ge}{cost:.2f} |"
        )
    return rows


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
        legacy = Path(myo_sim.__file__).parent / "models" / "legacy"
        found = {}
        for rel in MYO_MODELS:
            src = _source(rel)
            model = _compile_native(src)
            integrator = mujoco.mjtIntegrator(int(model.opt.integrator)).name.removeprefix("mjINT_").lower()
            acc = equal_accuracy(src)
            acc["native_model"] = model
            h, h_h = float(model.opt.timestep), acc["hill"].timestep
            at_own = _myo_rates(src)
            at_hill = at_own if h_h == h else _myo_rates(src, h_h)
            cost = (h / h_h) / at_hill["ratio"]
            found[rel] = (acc, at_hill, cost)
            ge = "" if acc["h_hill"] is not None else ">= "
            rows.append(
                _row(
                    f"MyoSuite {rel} converted ({model.nu} actuators)",
                    f"{integrator}, {model.opt.timestep:g} s",
                    at_own,
                    f"{ge}{cost:.2f} (Hill at {'h' if h_h == h else f'h/{round(h / h_h)}'})",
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
    if myo_sim is not None:
        rows += _cost_rows(found)
        finger = "finger/myofinger_v0.xml"
        fresh = fresh_process_check(legacy / finger)
        mem = found[finger][0]["tried"][0]
        rows += [
            "",
            f"Fresh process, {finger} as `hillmj convert` writes it, loaded by plain MuJoCo in a subprocess, at the "
            f"model's step against a twentieth of it: variation ratio {fresh['median']:.2f} / {fresh['worst']:.2f}, "
            f"angle {fresh['angle']:.1f} deg, healthy {fresh['healthy']}; in memory (`conversion(path).spec.compile()`): "
            f"{mem.median_ratio:.2f} / {mem.worst_ratio:.2f}, angle {mem.angle_difference:.1f} deg.",
        ]
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
