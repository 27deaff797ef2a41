"""Your own MuJoCo model with Hill muscles: MuJoCo ``<muscle>`` actuators become ``hillmj.muscle``.

:func:`conversion` takes an MJCF model (a path or an :class:`mujoco.MjSpec`) whose muscles are
MuJoCo muscles on tendons (``<muscle>``, or ``<general>`` with muscle dynamics, gain and bias),
and turns each into a ``hillmj.muscle`` plugin actuator in place - the same name, position in
the actuator list, tendon, ``ctrlrange``/``ctrllimited``, group - with parameters mapped from
the native ones (:func:`map_muscle`). Everything else in the model is left as it is.
:func:`convert` returns just the converted spec.

A converted actuator leaves its muscle default class for one of its own (``hillmj_muscle``,
under ``main``: an MJCF ``<plugin>`` actuator takes its gain and bias from its class) and keeps
the source's compiled ``lengthrange``, so :meth:`Conversion.to_xml` writes MJCF that compiles,
in any process, to the model the spec compiles to.

The mapping, muscle by muscle (the native values are those of the compiled source model, so
``force = -1`` and computed length ranges are resolved; ``L`` is MuJoCo's normalised fibre
length, ``L0 = (lengthrange[1] - lengthrange[0]) / (range[1] - range[0])`` its optimal fibre
length):

=====================  ==========================================================================
F_max                  MuJoCo's peak active force (``force``, or ``scale / acc0``)
l_CE,opt               ``L0``
l_SEE,0                the tendon's ``springlength`` where the model sets one (MyoSuite's newer
                       models carry OpenSim's tendon slack length there); otherwise MuJoCo's
                       rigid tendon length ``lengthrange[0] - range[0] L0``, divided by 1 + the
                       SEE strain at F_max, so the CE is at l_CE,opt where MuJoCo's fibre is,
                       at full isometric force
SEE shape              the human elbow set mus01 (Haeufle 2014): ΔU_nll 0.0425, ΔU_l 0.017,
                       ΔF_SEE,0 = 0.4 F_max (the stiffness scales with F_max; 6.8 % strain at F_max)
ΔW_asc, ΔW_des         MuJoCo's force-length is 0.5 halfway between ``lmin`` and 1 and between 1
                       and ``lmax``; F_isom is 0.5 there too (ν_asc 3, ν_des 1.5 of mus01)
PEE                    onset at L = 1 and MuJoCo's passive force at ``lmax`` (1.5 ``fpmax`` F_max),
                       with ν_PEE 2.5
tendon                 elastic; rigid where the elastic one is beyond the model's timestep and short
                       (:func:`tendon_choice`, ``tendon="auto"``)
a_rel,0, b_rel,0       a_rel,0 0.25 (mus01: the curvature MuJoCo's parabola does not have);
                       b_rel,0 = ``vmax`` a_rel,0, so the unloaded shortening velocity is
                       ``vmax`` L0 per second as in MuJoCo
F_e                    ``fvmax`` (MuJoCo's eccentric force asymptote)
S_e, D_SE, R_SE        mus01: 2, 0.3, 0.01
activation             Hatze (default; mus01's m 11.3 1/s, ν 3, ρ_c 7.22, ℓ_ρ 2.9, q0 0.005) or
                       Zajac with τ = ``timeconst[0]`` and β = ``timeconst[0] / timeconst[1]``
                       (q0 0.005)
l_MTC,ref              the MTC length at MuJoCo's fibre optimum, ``l_SEE(F_max) + L0``
=====================  ==========================================================================

Where the native data cannot determine a value the mapping says so: a tendon length that is
not positive (MuJoCo's ``range`` and ``lengthrange`` leave no room for a tendon beside a fibre
of length L0: 4 of the 5 muscles of MyoSuite's finger; none of myolegs_osl's, whose tendons state their slack
lengths) falls back to a tendon of
10 % of ``lengthrange[0]`` at F_max and an l_CE,opt that puts the middle of the length range at
the middle of ``range``, where MuJoCo's fibre works; an ``fvmax`` not above 1 falls back to
mus01's 1.5. Each fallback is a warning naming the muscle.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from ..params import (
    OPENSIM_NAMES,
    ContractileElement,
    Muscle,
    ParallelElastic,
    SerialDamping,
    SerialElastic,
    ZajacActivation,
    fold_pennation,
)
from ..presets import load_muscle
from .actuator import SafeTimestep, _integrator_name, _tendon_inverse_mass, plugin_config, safe_timesteps
from .plugin import PLUGIN_NAME

__all__ = [
    "ConversionError", "MuscleMapping", "Conversion", "map_muscle", "apply_overrides", "conversion", "convert",
    "ACTIVATIONS", "TENDONS", "INTEGRATORS", "OPENSIM_NAMES", "tendon_choice",
]  # fmt: skip

ACTIVATIONS = ("hatze", "zajac")
TENDONS = ("auto", "elastic", "rigid")
"""``tendon`` of :func:`conversion`: per muscle by the criterion of :func:`tendon_choice` (``auto``), or one form for all."""
INTEGRATORS = ("auto", "keep")
"""``integrator`` of :func:`conversion`: implicitfast where a rigid muscle's damping needs it (``auto``), or the source's."""

# the shape parameters of a human muscle: Haeufle et al. 2014's elbow extensor mus01
_HUMAN = load_muscle("mus01", activation="haeufle")
_SEE_FORCE_RATIO = _HUMAN.see.delta_f_see0 / _HUMAN.ce.f_max  # ΔF_SEE,0 / F_max = 0.4
_TENDON_FALLBACK = 0.1  # tendon share of the MTC's optimum length where the native data leave none


class ConversionError(ValueError):
    """The source model cannot be converted (no muscles, a muscle on a joint, an unreadable file)."""


@dataclass(frozen=True)
class MuscleMapping:
    """How one native muscle was mapped.

    Attributes:
        actuator: the actuator's name.
        muscle: the Hill muscle it became.
        sources: parameter name -> where its value came from.
        warnings: what the native data could not determine, and the fallback taken.
    """

    actuator: str
    muscle: Muscle
    sources: Mapping[str, str]
    warnings: tuple[str, ...] = ()

    def rows(self) -> list[dict[str, str]]:
        """One row per parameter: actuator, parameter, value, source."""
        values = {name: self.muscle.get(name) for name in self.muscle.parameter_names}
        values["l_mtc_ref"] = self.muscle.l_mtc_ref
        out = [{"actuator": self.actuator, "parameter": "activation", "value": self.muscle.activation_kind,
                "source": self.sources.get("activation", "")},
               {"actuator": self.actuator, "parameter": "tendon", "value": self.muscle.tendon,
                "source": self.sources.get("tendon", "")}]  # fmt: skip
        for name, value in values.items():
            out.append({"actuator": self.actuator, "parameter": name, "value": repr(float(value)),
                        "source": self.sources.get(name, "")})  # fmt: skip
        return out


@dataclass
class Conversion:
    """A converted model: its spec and the mapping of every muscle.

    Attributes:
        spec: the converted :class:`mujoco.MjSpec` (compile it; :meth:`to_xml` writes it as MJCF that
            compiles to the same model, which ``spec.to_xml()`` does not).
        muscles: the mappings, in actuator order.
        model_warnings: what the conversion changed or found in the model as a whole (its integrator).
    """

    spec: mujoco.MjSpec
    muscles: tuple[MuscleMapping, ...] = field(default_factory=tuple)
    model_warnings: tuple[str, ...] = ()

    @property
    def warnings(self) -> tuple[str, ...]:
        return (*self.model_warnings, *(w for m in self.muscles for w in m.warnings))

    def table(self) -> list[dict[str, str]]:
        """The per-muscle parameter table (long format: one row per muscle and parameter)."""
        return [row for m in self.muscles for row in m.rows()]

    def differences(self, model: mujoco.MjModel) -> dict[str, float]:
        """Where a compiled model is not the compiled :attr:`spec`: field -> largest difference.

        Every array, size, option, visual and statistic of ``mjModel`` is compared; a field of
        another shape or kind differs by ``inf``. Asset files are compared as the files they
        name, not as the path text (MuJoCo keeps the path as it was reached: through the
        written file's ``meshdir`` and relative to the working directory). Empty for the file
        :meth:`to_xml` writes, loaded by MuJoCo from where it was written.
        """
        ours, theirs = _model_fields(self.spec.compile()), _model_fields(model)
        out = {}
        for name in sorted(set(ours) | set(theirs)):
            a, b = ours.get(name), theirs.get(name)
            if a is not None and b is not None and a.shape == b.shape and a.dtype == b.dtype:
                if np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"):
                    continue
                if a.dtype.kind in "iufcb":
                    out[name] = float(np.nanmax(np.abs(a.astype(float) - b.astype(float))))
                    continue
            out[name] = math.inf
        return out

    def to_xml(self, directory: str | Path | None = None) -> str:
        """The converted model as MJCF text, its asset paths valid from ``directory``.

        The text compiles to the same model as :attr:`spec`: every number is written as the
        shortest text that reads back as the same double (MuJoCo's writer rounds to 6
        significant digits by default), and ``meshdir`` and ``texturedir`` are rewritten
        relative to ``directory`` (where the text will be saved; default: the source model's
        own directory), so the meshes and textures of the source model are found from there.
        """
        with _exact_numbers():
            text = self.spec.to_xml()
        root = ET.fromstring(text)
        _write_mesh_geom_poses(root, self.spec)
        source = Path(self.spec.modelfiledir or ".").resolve()
        target = (Path(directory) if directory is not None else source).resolve()
        if target != source:
            compiler = root.find("compiler")
            if compiler is None:
                compiler = ET.Element("compiler")
                root.insert(0, compiler)
            for attr in ("meshdir", "texturedir"):
                value = compiler.get(attr, "")
                if not Path(value).is_absolute():
                    compiler.set(attr, os.path.relpath(source / value, target))
        ET.indent(root, space="  ")
        return ET.tostring(root, encoding="unicode") + "\n"


def _model_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array and number of a compiled model, with those of its options, visual and
    statistics (``opt.timestep``, ``vis.global_.fovy``), by name."""
    out: dict[str, np.ndarray] = {}

    def walk(obj, prefix: str) -> None:
        for name in dir(obj):
            if name.startswith("_"):
                continue
            value = getattr(obj, name)
            if isinstance(value, np.ndarray):
                out[prefix + name] = value
            elif isinstance(value, bytes):
                out[prefix + name] = np.frombuffer(value, dtype=np.uint8)
            elif isinstance(value, (bool, int, float)):
                out[prefix + name] = np.asarray(value)
            elif type(value).__module__ == mujoco._structs.__name__ and not callable(value):
                walk(value, f"{prefix}{name}.")

    walk(model, "")
    # the path text (and the buffer it is part of) depends on how the file was reached; the
    # files it names are what the model is
    for name in ("paths", "npaths", "nbuffer"):
        out.pop(name, None)
    for kind in ("mesh", "hfield", "skin", "tex"):
        adr = out.pop(f"{kind}_pathadr", None)
        if adr is not None:
            files = [os.path.realpath(_path_at(model.paths, int(a))) if a >= 0 else "" for a in adr]
            out[f"{kind}_file"] = np.frombuffer("\0".join(files).encode(), dtype=np.uint8)
    return out


def _path_at(paths: np.ndarray, adr: int) -> str:
    """The NUL-terminated path at ``adr`` of ``mjModel.paths``."""
    end = adr
    while end < len(paths) and paths[end] != 0:
        end += 1
    return bytes(paths[adr:end]).decode()


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _write_mesh_geom_poses(root: ET.Element, spec: mujoco.MjSpec) -> None:
    """Geoms on meshes in the written tree as the spec gives them: ``pos``, ``quat``, ``mesh``.

    MuJoCo 4's writer writes a mesh geom's frame back from the compiled one, which the mesh's
    own frame has moved, and that undoing is off by rounding (``quat="1.0000000000000027 0 0 0"``
    for an authored identity), which moves the compiled geoms and the bodies' inertias; a
    primitive fitted to a mesh it writes as the fitted primitive, rounded the same way.
    """
    elements = list(root.find("worldbody").iter("geom"))
    geoms = list(spec.geoms)
    # the writer writes the bodies depth first and a body's geoms before its children, the order
    # of spec.geoms; names and meshes confirm each pair
    if len(elements) != len(geoms) or any(
        e.get("name", "") != g.name or (g.type == mujoco.mjtGeom.mjGEOM_MESH and e.get("mesh") != g.meshname)
        for e, g in zip(elements, geoms)
    ):
        raise RuntimeError(
            f"MuJoCo {mujoco.__version__} wrote the geoms in another order than the spec has them: expected the "
            "order of MuJoCo 4.0-4.2's writers"
        )
    for element, geom in zip(elements, geoms):
        if not geom.meshname or geom.type not in _MESH_GEOMS or not math.isnan(geom.fromto[0]):
            continue
        if geom.alt.type == mujoco.mjtOrientation.mjORIENTATION_QUAT:
            quat = geom.quat
        else:
            # what the compiler makes of an euler, axisangle, xyaxes or zaxis (units, sequence)
            quat = spec.resolve_orientation(spec.compiler.degree, spec.compiler.eulerseq, geom.alt)
        element.set("mesh", geom.meshname)
        element.set("pos", _numbers(geom.pos))
        element.set("quat", _numbers(quat))
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH:
            element.set("size", _numbers(geom.size))  # the compiler fits it to the mesh


# geoms whose frame the compiler takes from their mesh: the mesh itself, or a primitive fitted to it
_MESH_GEOMS = frozenset(
    getattr(mujoco.mjtGeom, f"mjGEOM_{kind}") for kind in ("MESH", "SPHERE", "CAPSULE", "ELLIPSOID", "CYLINDER", "BOX")
)


@functools.cache
def _xml_precision() -> tuple[Callable[[], int], Callable[[int], None]]:
    """libmujoco's getter and setter of its XML writer's number precision (0: exact).

    Both are exported but not in MuJoCo's headers (MuJoCo's own tests write exact XML with them);
    MuJoCo 4.0.1, 4.1.0 and 4.2.0 have them, and the round-trip tests (tests/test_mujoco_versions.py under
    each) hold the written files to the compiled spec.
    """
    here = Path(mujoco.__file__).parent
    names = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
    library = next((str(path) for name in names for path in sorted(here.glob(name))), "libmujoco (not found)")
    try:
        lib = ctypes.CDLL(library)
        get, put = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
    except (OSError, AttributeError) as exc:
        raise RuntimeError(
            f"MuJoCo {mujoco.__version__}'s library in {here} offers no way to write exact numbers in XML ({exc}): "
            "expected the precision setter that MuJoCo 4.0-4.2 export"
        ) from None
    get.restype, get.argtypes = ctypes.c_int, []
    put.restype, put.argtypes = None, [ctypes.c_int]
    return get, put


@contextlib.contextmanager
def _exact_numbers():
    """Within: MuJoCo's XML writer writes every number as the shortest text that reads back as it.

    The precision is MuJoCo's per thread, so the writer must run in this thread (it does).
    """
    get, put = _xml_precision()
    before = get()
    put(0)
    try:
        yield
    finally:
        put(before)


def _native_parameters(model: mujoco.MjModel, i: int, spec: mujoco.MjSpec, length0: float) -> dict[str, float]:
    g = model.actuator_gainprm[i]
    tendon = spec.tendon(model.tendon(int(model.actuator_trnid[i, 0])).name)
    springlength = float(tendon.springlength[0]) if tendon is not None and tendon.springlength[0] >= 0 else math.nan
    force = float(g[2]) if g[2] > 0 else float(g[3]) / max(float(model.actuator_acc0[i]), 1e-15)
    return {
        "range0": float(g[0]), "range1": float(g[1]), "force": force, "lmin": float(g[4]), "lmax": float(g[5]),
        "vmax": float(g[6]), "fpmax": float(g[7]), "fvmax": float(g[8]),
        "lr0": float(model.actuator_lengthrange[i, 0]), "lr1": float(model.actuator_lengthrange[i, 1]),
        "tau_act": float(model.actuator_dynprm[i, 0]), "tau_deact": float(model.actuator_dynprm[i, 1]),
        "force_given": float(g[2]) > 0,
        "springlength": springlength, "length0": length0,
    }  # fmt: skip


def map_muscle(name: str, native: Mapping[str, float], activation: str = "hatze") -> MuscleMapping:
    """The Hill muscle for one native MuJoCo muscle (see the module docstring for the mapping).

    Args:
        name: the actuator's name (for messages).
        native: MuJoCo's parameters of the compiled muscle: ``range0, range1, force, lmin,
            lmax, vmax, fpmax, fvmax, lr0, lr1`` (its length range), ``tau_act, tau_deact``,
            optionally ``springlength`` (its tendon's, NaN if unset) and ``length0`` (the
            tendon's length at the reference pose).
        activation: ``"hatze"`` or ``"zajac"``.

    Raises:
        ConversionError: naming the muscle, for native values that describe no muscle (a
            length range or operating range of no width, a non-positive force or vmax).
    """
    if activation not in ACTIVATIONS:
        raise ConversionError(f"activation {activation!r} is invalid: expected one of {', '.join(ACTIVATIONS)}")
    n = native
    warnings: list[str] = []
    src: dict[str, str] = {}
    width = n["range1"] - n["range0"]
    span = n["lr1"] - n["lr0"]
    if not (width > 0 and span > 0):
        raise ConversionError(
            f"muscle {name!r}: range = [{n['range0']:g}, {n['range1']:g}] and lengthrange = [{n['lr0']:g}, "
            f"{n['lr1']:g}] m describe no fibre (both need a positive width)"
        )
    if not (n["force"] > 0 and math.isfinite(n["force"])):
        raise ConversionError(f"muscle {name!r}: its force {n['force']!r} N is invalid: expected a positive force")
    if not n["vmax"] > 0:
        raise ConversionError(f"muscle {name!r}: vmax = {n['vmax']!r} is invalid: expected a positive velocity")
    f_max = n["force"]
    src["f_max"] = "force" if n["force_given"] else "scale / acc0 (force = -1)"

    h = _HUMAN
    strain = replace(h.see, delta_f_see0=_SEE_FORCE_RATIO * f_max).strain_at(f_max)  # mus01's 6.8 %
    l0 = span / width  # MuJoCo's optimal fibre length
    tendon = n["lr0"] - n["range0"] * l0  # MuJoCo's rigid tendon
    given = n.get("springlength", math.nan)
    if math.isfinite(given) and abs(given - n.get("length0", math.nan)) <= 1e-9 * given:
        warnings.append(
            f"muscle {name!r}: its tendon's springlength {given:.6g} m equals the tendon's length at the reference "
            "pose, which says nothing about a tendon slack length; using MuJoCo's range and lengthrange instead"
        )
        given = math.nan
    mid_range = 0.5 * (n["range0"] + n["range1"])
    if math.isfinite(given) and given > 0.0:
        # the tendon slack length the model states (MyoSuite's models carry OpenSim's there),
        # beside MuJoCo's optimal fibre length, which MyoSuite derives from OpenSim's too
        l_see0 = given
        l_ce_opt = l0
        src["l_see0"] = "the tendon's springlength (the model's tendon slack length)"
        src["l_ce_opt"] = "L0 = (lengthrange[1] - lengthrange[0]) / (range[1] - range[0])"
    elif tendon > 0.0:
        l_ce_opt = l0
        l_see0 = tendon / (1.0 + strain)
        src["l_ce_opt"] = "L0 = (lengthrange[1] - lengthrange[0]) / (range[1] - range[0])"
        src["l_see0"] = f"(lengthrange[0] - range[0] L0) / (1 + {strain:.3g}) (MuJoCo's tendon at F_max)"
    else:
        # MuJoCo's fibre takes the whole path and more; keep where it works on its force-length
        # curve instead: a tendon of 10 % of the shortest MTC, and the fibre optimum that puts the
        # middle of the length range at the middle of MuJoCo's operating range
        t = _TENDON_FALLBACK * n["lr0"]
        l_see0 = t / (1.0 + strain)
        l_ce_opt = (0.5 * (n["lr0"] + n["lr1"]) - t) / mid_range
        src["l_ce_opt"] = (
            f"fallback: (mid lengthrange - tendon) / mid range, the middle of the length range at L = {mid_range:.3g} "
            "as in MuJoCo"
        )
        src["l_see0"] = f"fallback: a tendon of {_TENDON_FALLBACK:.0%} of lengthrange[0] at F_max"
        warnings.append(
            f"muscle {name!r}: MuJoCo's range and lengthrange imply a tendon of {tendon:.4g} m (not positive) beside "
            f"a fibre of L0 = {l0:.4g} m; using a tendon of {_TENDON_FALLBACK:.0%} of lengthrange[0] "
            f"(l_SEE,0 = {l_see0:.4g} m) and l_CE,opt = {l_ce_opt:.4g} m, which puts the middle of the length range "
            f"at L = {mid_range:.3g}, the middle of MuJoCo's operating range"
        )
    see = SerialElastic(
        l_see0=l_see0,
        delta_u_nll=h.see.delta_u_nll,
        delta_u_l=h.see.delta_u_l,
        delta_f_see0=_SEE_FORCE_RATIO * f_max,
    )
    for key in ("delta_u_nll", "delta_u_l"):
        src[key] = "mus01 (human elbow extensor, Haeufle 2014)"
    src["delta_f_see0"] = f"{_SEE_FORCE_RATIO:g} F_max (mus01's ratio: SEE stiffness scales with F_max)"

    ln2 = math.log(2.0)
    nu_asc, nu_des = h.ce.nu_asc, h.ce.nu_des
    lmin, lmax = n["lmin"], n["lmax"]
    if not (lmin < 1.0 < lmax):
        raise ConversionError(
            f"muscle {name!r}: lmin = {lmin:g}, lmax = {lmax:g} are invalid: expected lmin < 1 < lmax"
        )
    dw_asc = (1.0 - 0.5 * (lmin + 1.0)) / ln2 ** (1.0 / nu_asc)
    dw_des = (0.5 * (1.0 + lmax) - 1.0) / ln2 ** (1.0 / nu_des)
    src["delta_w_asc"] = "F_isom = 0.5 where MuJoCo's force-length is: halfway between lmin and 1"
    src["delta_w_des"] = "F_isom = 0.5 where MuJoCo's force-length is: halfway between 1 and lmax"
    src["nu_asc"] = src["nu_des"] = "mus01"

    nu_pee = h.pee.nu_pee
    f_passive = 1.5 * n["fpmax"]  # MuJoCo's passive force at lmax, relative to F_max
    f_pee = f_passive / ((lmax - 1.0) / dw_des) ** nu_pee
    pee = ParallelElastic(l_pee0_rel=1.0, f_pee=f_pee, nu_pee=nu_pee)
    src["l_pee0_rel"] = "1 (MuJoCo's passive force starts at L = 1)"
    src["f_pee"] = "F_PEE(lmax) = MuJoCo's passive force there, 1.5 fpmax F_max"
    src["nu_pee"] = "mus01"

    f_e = n["fvmax"]
    src["f_e"] = "fvmax"
    if not f_e > 1.0:
        warnings.append(
            f"muscle {name!r}: fvmax = {f_e:g} gives no eccentric force enhancement (F_e must exceed 1); "
            f"using mus01's F_e = {h.ce.f_e:g}"
        )
        f_e = h.ce.f_e
        src["f_e"] = f"fallback: mus01 ({h.ce.f_e:g}; fvmax <= 1)"
    a_rel0 = h.ce.a_rel0
    ce = ContractileElement(
        f_max=f_max, l_ce_opt=l_ce_opt, delta_w_asc=dw_asc, delta_w_des=dw_des, nu_asc=nu_asc, nu_des=nu_des,
        a_rel0=a_rel0, b_rel0=n["vmax"] * a_rel0, f_e=f_e, s_e=h.ce.s_e,
    )  # fmt: skip
    src["a_rel0"] = "mus01 (MuJoCo's parabolic force-velocity has no Hill curvature)"
    src["b_rel0"] = "vmax a_rel,0: unloaded shortening at vmax L0 per second"
    src["s_e"] = "mus01 (MuJoCo's force-velocity has slope ratio 1)"
    sde = SerialDamping(d_se=h.sde.d_se, r_se=h.sde.r_se)
    src["d_se"] = src["r_se"] = "mus01"

    if activation == "zajac":
        tau, tau_d = n["tau_act"], n["tau_deact"]
        if not (tau > 0 and tau_d >= tau):
            raise ConversionError(
                f"muscle {name!r}: timeconst = ({tau:g}, {tau_d:g}) s is invalid for Zajac activation: expected "
                "0 < activation <= deactivation time constant"
            )
        act = ZajacActivation(tau=tau, beta=tau / tau_d, q0=h.activation.q0)
        src["tau"] = "timeconst[0] (MuJoCo's activation time constant)"
        src["beta"] = "timeconst[0] / timeconst[1]"
        src["q0"] = "mus01"
        src["activation"] = "Zajac (option)"
    else:
        act = h.activation
        for key in ("q0", "l_rho", "rho_c", "m", "nu"):
            src[key] = "mus01 (Haeufle 2014's Hatze activation)"
        src["activation"] = "Hatze (default)"
    l_mtc_ref = l_see0 * (1.0 + strain) + l_ce_opt
    src["l_mtc_ref"] = "l_SEE(F_max) + l_CE,opt: the MTC at its optimum"
    muscle = Muscle(ce=ce, pee=pee, see=see, sde=sde, activation=act, l_mtc_ref=l_mtc_ref, name=name,
                    variant=f"converted-{activation}")  # fmt: skip
    return MuscleMapping(actuator=name, muscle=muscle, sources=src, warnings=tuple(warnings))


def apply_overrides(mapping: MuscleMapping, values: Mapping[str, float], origin: str = "override") -> MuscleMapping:
    """The mapping with parameters replaced by given values (e.g. OpenSim's).

    ``values`` are flat parameter names of :class:`hillmj.Muscle` (and ``l_mtc_ref``), OpenSim's
    names (:data:`OPENSIM_NAMES`), ``pennation`` [rad], or ``tendon`` (``"elastic"`` or ``"rigid"``:
    the form of :attr:`hillmj.Muscle.tendon`, which :func:`conversion` then takes as given). Two rules
    keep the muscle consistent:
    a new F_max scales ΔF_SEE,0 with it (the tendon's stiffness relative to its muscle stays
    mus01's) unless ``delta_f_see0`` is given too, and a new l_CE,opt or l_SEE,0 moves
    ``l_mtc_ref`` (the MTC at its optimum) unless it is given. A pennation angle α0 at the
    optimum is folded into the line of action, as a rigid-pennation model does at the optimum:
    F_max cos α0 and l_CE,opt cos α0 (the Hill model here has no pennation of its own).

    Raises:
        ConversionError: naming the muscle and the key, for an unknown name or a value that is
            not a finite number or that the muscle rejects.
    """
    muscle = mapping.muscle
    given: dict[str, float] = {}
    tendon = None
    for key, value in values.items():
        if key == "tendon":
            tendon = str(value).strip()
            if tendon not in ("elastic", "rigid"):
                raise ConversionError(
                    f"muscle {mapping.actuator!r}: override tendon = {value!r} is invalid: expected 'elastic' or 'rigid'"
                )
            continue
        name = OPENSIM_NAMES.get(key, key)
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not math.isfinite(number):
            raise ConversionError(
                f"muscle {mapping.actuator!r}: override {key} = {value!r} is invalid: expected a finite number"
            )
        if name != "pennation" and name != "l_mtc_ref" and name not in muscle.parameter_names:
            known = ", ".join((*muscle.parameter_names, "l_mtc_ref", "tendon", *OPENSIM_NAMES))
            raise ConversionError(
                f"muscle {mapping.actuator!r}: override {key!r} is not a parameter: expected one of {known}"
            )
        given[name] = number
    src = dict(mapping.sources)
    changes = {k: v for k, v in given.items() if k != "pennation"}
    if "pennation" in given:
        alpha = given["pennation"]
        try:
            changes["f_max"], changes["l_ce_opt"] = fold_pennation(
                alpha, changes.get("f_max", muscle.ce.f_max), changes.get("l_ce_opt", muscle.ce.l_ce_opt)
            )
        except ValueError as exc:
            raise ConversionError(f"muscle {mapping.actuator!r}: {exc}") from None
        for name in ("f_max", "l_ce_opt"):
            src[name] = (
                f"{origin} x cos(pennation {alpha:.4g} rad)" if name in given else f"{src[name]} x cos(pennation)"
            )
    if "f_max" in changes and "delta_f_see0" not in changes:
        changes["delta_f_see0"] = muscle.see.delta_f_see0 / muscle.ce.f_max * changes["f_max"]
        src["delta_f_see0"] = f"{_SEE_FORCE_RATIO:g} F_max of the override (the SEE stiffness scales with F_max)"
    if ({"l_ce_opt", "l_see0"} & set(changes)) and "l_mtc_ref" not in changes:
        see = replace(muscle.see, **{k: changes[k] for k in ("l_see0", "delta_f_see0") if k in changes})
        strain = see.strain_at(changes.get("f_max", muscle.ce.f_max))
        l_see0 = see.l_see0
        changes["l_mtc_ref"] = l_see0 * (1.0 + strain) + changes.get("l_ce_opt", muscle.ce.l_ce_opt)
    for name in given:
        if name != "pennation" and not (name in ("f_max", "l_ce_opt") and "pennation" in given):
            src[name] = origin
    try:
        muscle = muscle.with_parameters(**changes)
        if tendon is not None:
            muscle = replace(muscle, tendon=tendon)
            src["tendon"] = origin
    except (ValueError, KeyError) as exc:
        raise ConversionError(f"muscle {mapping.actuator!r}: the overrides are invalid: {exc}") from None
    return MuscleMapping(mapping.actuator, muscle, src, mapping.warnings)


def _timestep_warning(check: SafeTimestep) -> str | None:
    """A warning if the model's timestep is beyond the muscle's safe one (:func:`safe_timesteps`)."""
    if not check.exceeded:
        return None
    at = {0.0: "at rest", 1.0: "at full stimulation"}.get(check.sigma, f"at stimulation {check.sigma:g}")
    partners = f" with {', '.join(check.partners)}" if check.partners else ""
    return (
        f"muscle {check.muscle!r}: its {check.mode}{partners} (linearised {at} at the reference pose, on the masses "
        f"the tendons move) makes {check.integrator} unstable beyond a timestep of {check.stable:.2g} s; the model's "
        f"timestep {check.timestep:g} s is {check.factor:.2f} times the safe step of half that: expect chatter, or "
        f"use a timestep of at most {check.safe:.2g} s"
    )


def _tendon_inverse_masses(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The inverse of the mass each tendon moves alone at the pose in ``data`` [1/kg]: the diagonal of
    J P Jᵀ, equality constraints imposed (benchmarks/bench_myo_timestep.py tabulates h ω from it)."""
    return np.diag(_tendon_inverse_mass(model, data)).copy()


# the modes of the elastic tendon that a rigid one does not have (safe_timesteps' names)
_TENDON_MODES = ("tendon-mass oscillation", "CE relaxation")
# rigid from this share of the elastic muscle's safe step: the margin covers what a linearisation at
# rest at one pose leaves out (the eccentric branch, other poses); measured at MyoSuite's 2 ms (the
# hand's thumb EPB at 1.00 of its safe step varies 5.7 times the fine run's force, its RI2-RI4 at
# 0.64-0.71 up to 1.9 times; no converted myo-sim muscle lies between 0.78 and 0.99)
_RIGID_FROM = 0.9
# and only for a tendon shorter than this many l_CE,opt: OpenSim's rule for where a rigid tendon is
# accurate (Millard et al. 2013); with mus01's 6.8 % strain at F_max the rigid form then leaves out
# less than 6.8 % of l_CE,opt of CE length
_SHORT_TENDON = 1.0


def tendon_choice(
    muscles: Mapping[str, Muscle], l_mtc, inverse_mass, timestep: float, *, integrator: str = "euler"
) -> list[tuple[bool, str]]:
    """Whether the converter makes each muscle's tendon rigid (``tendon="auto"``), and why.

    Rigid where the timestep check of the elastic muscle (:func:`hillmj.mujoco.actuator.safe_timesteps`,
    the check behind the converter's timestep warning: linearised at its rest states at σ = 0 and
    σ = 1, here each muscle alone on the mass its tendon moves) puts its safe step below
    the model's step (with a margin, :data:`_RIGID_FROM`) in a mode of its elastic tendon: the tendon
    against the mass it moves, or the CE's relaxation through the tendon. Alone, because the coupled
    check, in which every muscle on a joint pulls at full stimulation at once, finds 59 of the 63
    muscles of MyoSuite's arm beyond its 2 ms, where nine rigid tendons take the chatter away
    (benchmarks/bench_myo_timestep.py); the warning keeps the coupled check. A rigid tendon has neither; what it adds to the joints is its
    force-velocity damping, which implicitfast integrates implicitly (:func:`conversion`'s
    ``integrator``). A step limited by the activation dynamics is no reason, and a long tendon
    (l_SEE,0 >= l_CE,opt) stays elastic whatever the step: OpenSim takes a rigid tendon only for a
    shorter one, where it leaves out little, the tendon's stretch up to F_max, l_SEE(F_max) -
    l_SEE,0, which the reason states relative to l_CE,opt (the timestep warning then says what step
    the long one needs).

    Args:
        muscles: the muscles by actuator name (taken as elastic), in the order of ``l_mtc``.
        l_mtc: their tendon lengths at the reference pose [m].
        inverse_mass: J M⁻¹ Jᵀ of their tendons there, equality constraints imposed [1/kg].
        timestep: the model's timestep [s].
        integrator: the model's integrator (``"euler"``, ``"implicit"``, ``"implicitfast"``, ``"rk4"``).

    Returns:
        Per muscle ``(rigid, reason)``.
    """
    elastic = {name: replace(m, tendon="elastic") for name, m in muscles.items()}
    l_mtc, inverse_mass = np.asarray(l_mtc, dtype=float), np.asarray(inverse_mass, dtype=float)
    checks = [
        safe_timesteps(
            {name: m}, l_mtc[k : k + 1], inverse_mass[k : k + 1, k : k + 1], timestep, integrator=integrator
        )[0]
        for k, (name, m) in enumerate(elastic.items())
    ]
    out = []
    for check, muscle in zip(checks, elastic.values()):
        step = f"its safe step {check.safe:.2g} s ({check.mode})"
        stretch = (muscle.l_see_loaded - muscle.see.l_see0) / muscle.ce.l_ce_opt
        length = muscle.see.l_see0 / muscle.ce.l_ce_opt
        beyond = check.factor > _RIGID_FROM and check.mode in _TENDON_MODES
        if beyond and length >= _SHORT_TENDON:
            out.append((False, (
                f"auto: elastic: {step} is {1 / check.factor:.2f} times the model's timestep {timestep:g} s, but the "
                f"tendon is long, l_SEE,0 = {length:.3g} l_CE,opt (OpenSim takes a rigid one below {_SHORT_TENDON:g}): "
                f"a rigid tendon would leave out a stretch of {stretch:.0%} of l_CE,opt"
            )))  # fmt: skip
        elif beyond:
            out.append((True, (
                f"auto: rigid: {step} with an elastic tendon is {1 / check.factor:.2f} times the model's timestep "
                f"{timestep:g} s, below {1 / _RIGID_FROM:.2f}, and the tendon short, l_SEE,0 = {length:.2g} l_CE,opt: "
                f"the rigid form leaves out its stretch up to F_max, {stretch:.2%} of l_CE,opt"
            )))  # fmt: skip
        else:
            out.append((False, f"auto: elastic: {step} is {1 / check.factor:.2f} times the model's timestep {timestep:g} s"
                               if check.mode in _TENDON_MODES or check.mode == "none"
                               else f"auto: elastic: {step} is the activation's, not the tendon's"))  # fmt: skip
    return out


def _explicit_damping(muscle: Muscle, inverse_mass: float, timestep: float) -> float:
    """h d/m of a rigid muscle: its largest force-velocity damping d = S_e d_CE(1) on the mass it moves
    (explicit Euler on a damper needs h d/m < 2; monotone below 1)."""
    return timestep * muscle.ce.s_e * muscle.ce_damping(1.0) * max(inverse_mass, 0.0)


_PLUGIN_CLASS = "hillmj_muscle"
_INSTANCE = "hillmj_muscles"  # the plugin instance of the converted muscles
_RIGID_CLASS = "hillmj_muscle_rigid"


def _set_plugin_actuator(act) -> None:
    """The dynamics, gain and bias of a ``hillmj.muscle`` actuator (or class): the plugin's own."""
    act.dyntype = mujoco.mjtDyn.mjDYN_USER
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_NONE
    act.gainprm = [1.0] + [0.0] * 9
    act.biasprm = [0.0] * 10
    act.dynprm = [1.0] + [0.0] * 9
    act.actdim = 2
    act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _plugin_class(spec: mujoco.MjSpec) -> mujoco.MjsDefault:
    """A default class for converted actuators, under ``main``, named ``hillmj_muscle`` (or with a
    suffix where the model has a class of that name)."""
    name = _PLUGIN_CLASS
    while spec.find_default(name) is not None:
        name = f"{name}_"
    cls = spec.add_default(name, spec.default)
    _set_plugin_actuator(cls.actuator)
    return cls


def _set_rigid_actuator(act) -> None:
    """A rigid muscle's third state and gain: act[2] holds its damping dF_MTC/dv_MTC, which MuJoCo's
    implicit integrators read through an affine gain "0 0 -1" (hill_muscle.c, check_damping_state)."""
    act.actdim = 3
    act.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
    act.gainprm = [0.0, 0.0, -1.0] + [0.0] * 7


def _rigid_class(spec: mujoco.MjSpec, parent: mujoco.MjsDefault) -> mujoco.MjsDefault:
    """The class of rigid converted muscles, under the Hill class (``hillmj_muscle_rigid``, or with a suffix)."""
    name = _RIGID_CLASS
    while spec.find_default(name) is not None:
        name = f"{name}_"
    cls = spec.add_default(name, parent)
    _set_plugin_actuator(cls.actuator)
    _set_rigid_actuator(cls.actuator)
    return cls


def _is_native_muscle(act) -> bool:
    return (
        act.dyntype == mujoco.mjtDyn.mjDYN_MUSCLE
        and act.gaintype == mujoco.mjtGain.mjGAIN_MUSCLE
        and act.biastype == mujoco.mjtBias.mjBIAS_MUSCLE
    )


def _load(source: str | Path | mujoco.MjSpec) -> mujoco.MjSpec:
    if isinstance(source, mujoco.MjSpec):
        return source.copy()
    path = Path(source)
    if not path.is_file():
        raise ConversionError(f"{path}: no such model file")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo's parser raises ValueError with its message
        raise ConversionError(f"{path}: not a model MuJoCo can read ({str(exc).strip()})") from None


def conversion(
    source: str | Path | mujoco.MjSpec,
    *,
    activation: str = "hatze",
    tendon: str = "auto",
    integrator: str = "auto",
    muscles: Mapping[str, Muscle] | None = None,
    overrides: Mapping[str, Mapping[str, float]] | None = None,
    overrides_origin: str = "override",
) -> Conversion:
    """Convert the MuJoCo muscles of a model into ``hillmj.muscle`` actuators.

    Args:
        source: an MJCF file or an :class:`mujoco.MjSpec` (not modified).
        activation: ``"hatze"`` (default) or ``"zajac"`` for every converted muscle.
        tendon: ``"auto"`` (default): a rigid tendon where the elastic one is beyond the model's
            timestep (:func:`tendon_choice`), elastic elsewhere; ``"elastic"`` or ``"rigid"`` for
            every muscle. A muscle given in ``muscles`` or with a ``tendon`` override keeps its own.
            The table's ``tendon`` row says which form each muscle has and why.
        integrator: ``"auto"`` (default): a model integrated by Euler gets implicitfast where a
            rigid muscle's force-velocity damping on the mass it moves is beyond explicit Euler
            (h d/m > 1), so that MuJoCo integrates it implicitly, as its own muscles need there;
            ``"keep"``: the source's integrator, with a warning where it is explicit and such a
            muscle exists.
        muscles: Hill muscles that replace the mapped ones, by actuator name; their sources say so.
        overrides: per actuator name, parameter values that replace mapped ones
            (:func:`apply_overrides`: flat names, OpenSim's names, ``pennation``, ``tendon``).
        overrides_origin: the source the table gives for overridden values (e.g. the file).

    Returns:
        The :class:`Conversion` (spec and per-muscle mapping).

    Raises:
        ConversionError: for an unreadable file, a model without MuJoCo muscles, a muscle that
            does not act on a tendon, unmappable native values, or ``muscles`` naming an
            actuator that is not a converted muscle.
    """
    if tendon not in TENDONS:
        raise ConversionError(f"tendon {tendon!r} is invalid: expected one of {', '.join(TENDONS)}")
    if integrator not in INTEGRATORS:
        raise ConversionError(f"integrator {integrator!r} is invalid: expected one of {', '.join(INTEGRATORS)}")
    spec = _load(source)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ConversionError(f"the source model does not compile: {str(exc).strip()}") from None
    names = [a.name for a in spec.actuators if _is_native_muscle(a)]
    if not names:
        raise ConversionError(
            "the model has no MuJoCo muscles to convert (<muscle>, or <general> with dyntype, gaintype and biastype "
            '"muscle")'
        )
    for name in names:
        i = model.actuator(name).id
        if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_TENDON:
            kind = mujoco.mjtTrn(int(model.actuator_trntype[i])).name.removeprefix("mjTRN_").lower()
            raise ConversionError(
                f"muscle {name!r} acts on a {kind}, not a tendon: a Hill muscle-tendon complex is a tendon "
                "(give it a <fixed> or <spatial> tendon)"
            )
    for what, given in (("muscles", muscles), ("overrides", overrides)):
        extra = sorted(set(given or {}) - set(names))
        if extra:
            raise ConversionError(
                f"{what} names {extra[0]!r}, which is not a MuJoCo muscle of the model (its muscles: {', '.join(names)})"
            )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # the reference pose qpos0: tendon lengths, mass matrix
    # One instance for all converted muscles, with per-actuator values: the plugin evaluates an
    # instance's muscles two at a time, and MuJoCo dispatches once per instance, not per muscle.
    instance = _INSTANCE
    taken = {p.name for p in spec.plugins}
    while instance in taken:  # instances have their own namespace, shared with other plugins
        instance = f"{instance}_hill"
    timestep = float(model.opt.timestep)
    mappings = []
    for name in names:
        i = model.actuator(name).id
        length0 = float(data.ten_length[model.actuator_trnid[i, 0]])
        mapping = map_muscle(name, _native_parameters(model, i, spec, length0), activation)
        if muscles and name in muscles:
            given = muscles[name]
            mapping = MuscleMapping(
                name, given, dict.fromkeys(list(mapping.sources) + ["activation", "tendon"], "given")
            )
        if overrides and name in overrides:
            mapping = apply_overrides(mapping, overrides[name], overrides_origin)
        mappings.append(mapping)
    # the timestep check on the source model: the converted one has the same joints, tendons and pose
    tendons = model.actuator_trnid[[model.actuator(name).id for name in names], 0]
    l_mtc, inverse_mass = data.ten_length[tendons], _tendon_inverse_mass(model, data)[np.ix_(tendons, tendons)]
    free = [
        k
        for k, name in enumerate(names)
        if not ((muscles and name in muscles) or "tendon" in (overrides or {}).get(name, {}))
    ]
    mappings = _with_tendons(mappings, free, tendon, l_mtc, inverse_mass, model)
    elastic = [k for k, m in enumerate(mappings) if m.muscle.tendon == "elastic"]
    checks = safe_timesteps(
        {mappings[k].actuator: mappings[k].muscle for k in elastic}, l_mtc[elastic],
        inverse_mass[np.ix_(elastic, elastic)], timestep, integrator=_integrator_name(model),
    ) if elastic else ()  # fmt: skip
    for k, check in zip(elastic, checks):
        too_long = _timestep_warning(check)
        if too_long:
            mappings[k] = replace(mappings[k], warnings=(*mappings[k].warnings, too_long))
    damping = {m.actuator: _explicit_damping(m.muscle, float(inverse_mass[k, k]), timestep)
               for k, m in enumerate(mappings) if m.muscle.tendon == "rigid"}  # fmt: skip
    notes = _integrator_for_damping(spec, damping, timestep, integrator)
    spec.activate_plugin(PLUGIN_NAME)
    hill_class = _plugin_class(spec)
    rigid_class = None
    for name, mapping in zip(names, mappings):
        i = model.actuator(name).id
        act = spec.actuator(name)
        # in place, so the actuator keeps its position (ctrl index), tendon, ctrlrange and group;
        # the bindings cannot give a native actuator an inline config, hence a named instance
        act.plugin.plugin_name = PLUGIN_NAME
        act.plugin.name = instance
        act.plugin.active = True
        # a written <plugin> actuator has no gaintype, biastype, gainprm or biasprm of its own:
        # it takes them from its class, which must not be the muscle class it came from
        act.classname = hill_class
        _set_plugin_actuator(act)
        if mapping.muscle.tendon == "rigid":
            rigid_class = rigid_class or _rigid_class(spec, hill_class)
            act.classname = rigid_class
            _set_rigid_actuator(act)
        # the source's (maybe computed) length range, kept: MuJoCo would compute none for a
        # plugin actuator, and one that reloads as a muscle would be computed as one
        act.lengthrange = model.actuator_lengthrange[i].tolist()
    plugin = spec.add_plugin(name=instance, plugin_name=PLUGIN_NAME, active=True)
    plugin.config = plugin_config([mapping.muscle for mapping in mappings])
    return Conversion(spec=spec, muscles=tuple(mappings), model_warnings=notes)


def _with_tendons(mappings, free, tendon, l_mtc, inverse_mass, model) -> list[MuscleMapping]:
    """The mappings with the tendon form of ``tendon`` for the muscles ``free`` (indices; the others
    keep their given form): auto decides by :func:`tendon_choice`. The form's source says why, and a
    rigid one gets a warning that does."""
    out = list(mappings)
    if tendon == "auto" and free:
        decided = tendon_choice(
            {out[k].actuator: out[k].muscle for k in free}, l_mtc[free], inverse_mass[np.ix_(free, free)],
            float(model.opt.timestep), integrator=_integrator_name(model),
        )  # fmt: skip
    else:
        decided = [(tendon == "rigid", f"tendon = '{tendon}' for every muscle")] * len(free)
    for k, (rigid, why) in zip(free, decided):
        mapping = out[k]
        warnings = (
            (*mapping.warnings, f"muscle {mapping.actuator!r}: rigid tendon ({why})") if rigid else mapping.warnings
        )
        muscle = replace(mapping.muscle, tendon="rigid" if rigid else "elastic")
        out[k] = MuscleMapping(mapping.actuator, muscle, {**mapping.sources, "tendon": why}, warnings)
    return out


_EXPLICIT = {mujoco.mjtIntegrator.mjINT_EULER: "Euler", mujoco.mjtIntegrator.mjINT_RK4: "RK4"}


def _integrator_for_damping(spec: mujoco.MjSpec, damping: Mapping[str, float], timestep: float, integrator: str):
    """implicitfast for a model integrated by Euler whose rigid muscles' damping is beyond explicit
    Euler (``auto``), and what was done or is left, as model warnings."""
    if not damping:
        return ()
    worst = max(damping, key=damping.get)
    kind = _EXPLICIT.get(spec.option.integrator)
    if kind is None or damping[worst] <= 1.0:
        return ()
    beyond = sum(1 for v in damping.values() if v > 1.0)
    found = (
        f"{beyond} rigid muscle(s) put force-velocity damping on what they move that {kind} at h = {timestep:g} s "
        f"integrates explicitly beyond its reach (h d/m up to {damping[worst]:.3g}, muscle {worst!r}; explicit needs "
        "h d/m < 2)"
    )
    if integrator == "auto" and kind == "Euler":
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        return (
            f"model: {found}: the converted model uses implicitfast, which integrates it implicitly (MuJoCo's own "
            "muscles need it there too); integrator='keep' (--integrator keep) leaves Euler",
        )
    return (f"model: {found}: expect chatter; the implicitfast integrator integrates it implicitly",)


def convert(
    source: str | Path | mujoco.MjSpec,
    *,
    activation: str = "hatze",
    tendon: str = "auto",
    integrator: str = "auto",
    muscles=None,
    overrides=None,
) -> mujoco.MjSpec:
    """The converted :class:`mujoco.MjSpec` of :func:`conversion`."""
    return conversion(source, activation=activation, tendon=tendon, integrator=integrator, muscles=muscles,
                      overrides=overrides).spec  # fmt: skip
