"""The MuJoCo engine plugin ``hillmj.muscle``: the library, loading it, and its C API.

The plugin (``hill_muscle.c`` with the model in ``hill_model.c``) is a shared library compiled
for the MuJoCo that runs, on first use, with the headers the ``mujoco`` wheel ships (see
:mod:`hillmj.mujoco.plugin._library`: one build per MuJoCo version, kept for the next process).
Any MuJoCo host loads it::

    import mujoco
    mujoco.mj_loadPluginLibrary(hillmj.mujoco.PLUGIN_LIBRARY)   # or simulate's plugin directory

after which MJCF models with ``hillmj.muscle`` actuators compile and run, in C, C++, Python or
the viewer. ``import mujoco`` does this through hillmj's ``mujoco.plugins`` entry point, and
``import hillmj.mujoco`` once per process (:func:`load`); ``python -m hillmj.mujoco.plugin``
prints the library's path (building it if needed), for hosts outside Python.

Besides registering the plugin, the library exports a small C API (``hillmj_*`` functions) that
this module wraps: how the plugin reads each actuator's parameters from the config
(:func:`actuator_config`, and :func:`instance_config` for an instance's shared ones), the
layout of its per-actuator plugin state (:data:`STATUS_FIELDS`), the config keys with their
defaults (:func:`config_keys`), and the C force law, activation dynamics and equilibrium
(:func:`force_law`, :func:`activation_rate`, :func:`activity`, :func:`equilibrium`), so tests can
hold the C model against :mod:`hillmj.kernels`.
"""

from __future__ import annotations


def register() -> None:
    """Load the plugin now, unless this module is still being imported (see below); the
    ``mujoco.plugins`` entry point (:func:`hillmj._mujoco_entry.register`) calls it."""
    # Defined before `import mujoco` below: when this module is what imports mujoco, mujoco calls
    # the entry point while the module is incomplete, and the module loads the plugin itself once complete.
    if _COMPLETE:
        load()


_COMPLETE = False

import ctypes  # noqa: E402
import functools  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from . import _library  # noqa: E402
from ._library import PluginError  # noqa: E402

__all__ = [
    "PLUGIN_NAME",
    "PLUGIN_LIBRARY",
    "PluginError",
    "ConfigKey",
    "load",
    "register",
    "plugin_slot",
    "config_keys",
    "STATUS_FIELDS",
    "STATUS_TEXT",
    "actuator_config",
    "instance_config",
    "instance_tendon",
    "actuator_tendon",
    "force_law",
    "force_law_rigid",
    "force_law_pairs",
    "cbrt",
    "activation_rate",
    "activity",
    "equilibrium",
]

PLUGIN_NAME = "hillmj.muscle"
MUJOCO_DIR = Path(mujoco.__file__).parent
PLUGIN_LIBRARY: str = str(_library.library_path(mujoco.mj_versionString()))
"""Path of the plugin library for the running MuJoCo (built by :func:`load` if it was missing), a
``str`` as ``mujoco.mj_loadPluginLibrary`` takes it."""


@dataclass(frozen=True)
class ConfigKey:
    """One MJCF ``<config key=... value=.../>`` key of ``hillmj.muscle``.

    Attributes:
        key: the key (a flat parameter name of :class:`hillmj.Muscle` or a plugin option).
        doc: symbol and unit, or the accepted words.
        default: the value when the key is missing (None for the word keys, whose defaults are
            ``hatze``, ``compact``, ``true`` and ``elastic``).
    """

    key: str
    doc: str
    default: float | None


# hillmj_instance_config and hillmj_actuator_config: (model, instance or actuator id, p, &kind, a,
# extra, err, len) -> 0 or -1
_CONFIG_SIGNATURE = (
    ctypes.c_int,
    [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.c_void_p, ctypes.c_void_p,
     ctypes.c_char_p, ctypes.c_int],
)  # fmt: skip

_SIGNATURES = {
    "hillmj_built_mujoco_version": (ctypes.c_int, []),
    "hillmj_plugin_slot": (ctypes.c_int, []),
    "hillmj_nkey": (ctypes.c_int, []),
    "hillmj_key": (ctypes.c_char_p, [ctypes.c_int]),
    "hillmj_key_doc": (ctypes.c_char_p, [ctypes.c_int]),
    "hillmj_key_default": (ctypes.c_double, [ctypes.c_int]),
    "hillmj_nstatus": (ctypes.c_int, []),
    "hillmj_status_field": (ctypes.c_char_p, [ctypes.c_int]),
    "hillmj_ncodes": (ctypes.c_int, []),
    "hillmj_status_text": (ctypes.c_char_p, [ctypes.c_int]),
    "hillmj_instance_config": _CONFIG_SIGNATURE,
    "hillmj_actuator_config": _CONFIG_SIGNATURE,
    "hillmj_actuator_rigid": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]),
    "hillmj_instance_rigid": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]),
    "hillmj_force_law_rigid": (
        None,
        [ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p],
    ),
    "hillmj_force_law": (
        None,
        [ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p],
    ),
    "hillmj_force_law_pairs": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]),
    "hillmj_cbrt": (None, [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]),
    "hillmj_activation_rate": (
        ctypes.c_double,
        [ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.c_void_p],
    ),
    "hillmj_activity": (
        ctypes.c_double,
        [ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.c_void_p],
    ),
    "hillmj_equilibrium": (
        ctypes.c_int,
        [ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p],
    ),
    "hillmj_rest_state": (
        ctypes.c_int,
        [ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p],
    ),
}


@functools.cache
def load() -> ctypes.CDLL:
    """Load the plugin into MuJoCo's registry (once per process), building it first for the running
    MuJoCo if this machine has no build yet, and return its C API.

    Raises:
        PluginError: if there is no build for the running MuJoCo and none can be made (no
            compiler, no headers, an unsupported version), or the library does not load; the
            message names the running version, the versions built here, and the fix.
    """
    running = mujoco.mj_versionString()
    path = str(_library.build(running, MUJOCO_DIR))
    try:
        mujoco.mj_loadPluginLibrary(path)
        lib = ctypes.CDLL(path)
    except Exception as exc:  # mujoco.FatalError or OSError, with the loader's message
        raise PluginError(
            f"cannot load the {PLUGIN_NAME} plugin library {path} into MuJoCo {running} ({str(exc).strip()}); "
            f"remove it to have it rebuilt, or set {_library.ENV_DIR} to another directory"
        ) from None
    for name, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    built = int(lib.hillmj_built_mujoco_version())
    if built != mujoco.mj_version():
        version = f"{built // 1000000}.{built // 1000 % 1000}.{built % 1000}"
        raise PluginError(
            f"the {PLUGIN_NAME} plugin library {path} was built against MuJoCo {version} but this process runs "
            f"MuJoCo {running}: remove it to have it rebuilt for {running}"
        )
    if lib.hillmj_plugin_slot() < 0:
        raise PluginError(f"the {PLUGIN_NAME} plugin library {path} loaded but did not register the plugin")
    return lib


def plugin_slot() -> int:
    """MuJoCo's registry slot of ``hillmj.muscle`` (what ``MjModel.plugin`` holds per instance)."""
    return int(load().hillmj_plugin_slot())


@functools.cache
def config_keys() -> tuple[ConfigKey, ...]:
    """Every config key the plugin accepts, in its attribute order, with its default."""
    lib = load()
    out = []
    for k in range(lib.hillmj_nkey()):
        default = float(lib.hillmj_key_default(k))
        out.append(ConfigKey(lib.hillmj_key(k).decode(), lib.hillmj_key_doc(k).decode(),
                             None if np.isnan(default) else default))  # fmt: skip
    return tuple(out)


def _status_layout() -> tuple[tuple[str, ...], dict[int, str]]:
    lib = load()
    fields = tuple(lib.hillmj_status_field(k).decode() for k in range(lib.hillmj_nstatus()))
    texts = {c: lib.hillmj_status_text(c).decode() for c in range(lib.hillmj_ncodes())}
    return fields, texts


STATUS_FIELDS: tuple[str, ...]
"""Names of the per-actuator plugin state (``MjData.plugin_state``), in order."""
STATUS_TEXT: dict[int, str]
"""What each status code means (0: ok)."""
STATUS_FIELDS, STATUS_TEXT = _status_layout()  # loads the plugin


def _read_config(fn, model: mujoco.MjModel, index: int) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    from ... import kernels as K  # numba: not on the path of `import mujoco` (see register)

    p = np.zeros(K.N_MTC + 1)
    a = np.zeros(K.N_ACT)
    extra = np.zeros(2)
    kind = ctypes.c_int(0)
    err = ctypes.create_string_buffer(1024)
    rc = fn(model._address, int(index), p.ctypes.data, ctypes.byref(kind), a.ctypes.data, extra.ctypes.data, err, 1024)
    if rc != 0:
        raise ValueError(err.value.decode())
    return p, int(kind.value), a, extra


def actuator_config(model: mujoco.MjModel, actuator: int) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """How the plugin reads the parameters of actuator ``actuator`` (its id) of ``model``.

    Returns:
        ``(p, kind, a, extra)``: the packed MTC parameters and activation (the layout of
        :func:`hillmj.kernels.pack`) and ``extra = (l_mtc_ref [m], initial_sigma)``.

    Raises:
        ValueError: with the plugin's message for an actuator that is not a Hill muscle or an
            invalid config (naming instance, actuator and key).
    """
    return _read_config(load().hillmj_actuator_config, model, actuator)


def instance_config(model: mujoco.MjModel, instance: int) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """How the plugin reads instance ``instance`` of ``model``, whose actuators share their parameters.

    Returns:
        ``(p, kind, a, extra)`` as :func:`actuator_config`.

    Raises:
        ValueError: with the plugin's message (naming instance and key) for an invalid config, or
            for an instance with values per actuator that differ (read those with
            :func:`actuator_config`).
    """
    return _read_config(load().hillmj_instance_config, model, instance)


def _read_tendon(fn, model: mujoco.MjModel, index: int) -> str:
    err = ctypes.create_string_buffer(1024)
    rc = fn(model._address, int(index), err, 1024)
    if rc < 0:
        raise ValueError(err.value.decode())
    return "rigid" if rc else "elastic"


def actuator_tendon(model: mujoco.MjModel, actuator: int) -> str:
    """The tendon form of actuator ``actuator`` (its id) of ``model`` as the plugin reads it: ``"elastic"`` or
    ``"rigid"`` (config key ``tendon``, per actuator like every key).

    Raises:
        ValueError: with the plugin's message, as :func:`actuator_config`.
    """
    return _read_tendon(load().hillmj_actuator_rigid, model, actuator)


def instance_tendon(model: mujoco.MjModel, instance: int) -> str:
    """The tendon form of instance ``instance`` of ``model``, whose actuators share it: ``"elastic"`` or ``"rigid"``.

    Raises:
        ValueError: with the plugin's message for an invalid config, or for an instance whose actuators
            differ in tendon form (read those with :func:`actuator_tendon`).
    """
    return _read_tendon(load().hillmj_instance_rigid, model, instance)


def force_law_rigid(l_mtc: float, v_mtc: float, q: float, p: np.ndarray) -> np.ndarray:
    """The C rigid-tendon force law: ``(F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch, dF_MTC/dv_MTC)``,
    the last the damping [N s/m] the plugin hands MuJoCo's implicit integrators (act[2])."""
    p = np.ascontiguousarray(p, dtype=float)
    out = np.empty(9)
    load().hillmj_force_law_rigid(float(l_mtc), float(v_mtc), float(q), p.ctypes.data, out.ctypes.data)
    return out


def force_law(l_ce: float, l_mtc: float, v_mtc: float, q: float, p: np.ndarray) -> np.ndarray:
    """The C force law: ``(F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch)``."""
    p = np.ascontiguousarray(p, dtype=float)
    out = np.empty(8)
    load().hillmj_force_law(float(l_ce), float(l_mtc), float(v_mtc), float(q), p.ctypes.data, out.ctypes.data)
    return out


def force_law_pairs(states: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, int]:
    """The C force law of the rows ``(l_CE, l_MTC, v_MTC, q)`` of ``states``, two at a time as the
    plugin evaluates the muscles of one instance.

    Args:
        states: ``(n, 4)`` rows.
        p: the packed MTC parameters (:func:`hillmj.kernels.pack`) for every row, or ``(n, 20)``
            rows of them, one per state.

    Returns:
        ``(out, paired)``: an ``(n, 8)`` array of :func:`force_law`'s columns, and how many pairs of
        rows were evaluated in one two-lane pass (those whose parameters share the power kinds).
    """
    states = np.ascontiguousarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != 4:
        raise ValueError(f"states of shape {states.shape} are invalid: expected (n, 4) rows (l_CE, l_MTC, v_MTC, q)")
    n = states.shape[0]
    p = np.asarray(p, dtype=float)
    rows = np.ascontiguousarray(np.broadcast_to(p, (n, p.shape[-1])) if p.ndim == 1 else p)
    if rows.shape != (n, 20):
        raise ValueError(f"parameters of shape {p.shape} are invalid: expected (20,) or ({n}, 20)")
    out = np.empty((n, 8))
    paired = load().hillmj_force_law_pairs(states.ctypes.data, n, rows.ctypes.data, out.ctypes.data)
    return out, int(paired)


def cbrt(x: np.ndarray) -> np.ndarray:
    """The plugin's own cube root (``hm_cbrt``, used for w^(4/3) in the compact Hatze rate), elementwise."""
    x = np.ascontiguousarray(x, dtype=float)
    out = np.empty_like(x)
    load().hillmj_cbrt(x.ctypes.data, out.ctypes.data, x.size)
    return out


def activation_rate(state: float, sigma: float, l_ce: float, l_opt: float, kind: int, a: np.ndarray) -> float:
    """The C activation dynamics: d(activation variable)/dt."""
    a = np.ascontiguousarray(a, dtype=float)
    return float(load().hillmj_activation_rate(state, sigma, l_ce, l_opt, int(kind), a.ctypes.data))


def activity(state: float, l_ce: float, l_opt: float, kind: int, a: np.ndarray) -> float:
    """The C activity q of an activation variable."""
    a = np.ascontiguousarray(a, dtype=float)
    return float(load().hillmj_activity(state, l_ce, l_opt, int(kind), a.ctypes.data))


def equilibrium(
    l_mtc: float, sigma: float, p: np.ndarray, kind: int, a: np.ndarray
) -> tuple[float, float, float] | None:
    """The C isometric equilibrium at l_MTC and σ: ``(l_CE, activation variable, q*)``, or None if there is none."""
    p = np.ascontiguousarray(p, dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    out = np.empty(3)
    if load().hillmj_equilibrium(float(l_mtc), float(sigma), p.ctypes.data, int(kind), a.ctypes.data, out.ctypes.data):
        return None
    return float(out[0]), float(out[1]), float(out[2])


def rest_state(l_mtc: float, sigma: float, p: np.ndarray, kind: int, a: np.ndarray) -> tuple[float, float, float, bool]:
    """The state the plugin starts a muscle from after a reset: ``(l_CE, activation variable, q, slack)``.

    The isometric equilibrium where there is one; otherwise (a tendon too short to be stretched)
    the slack rest state l_CE = min(l_PEE,0, l_MTC) with the steady activation at σ, ``slack``
    True. Raises ValueError for a non-positive l_MTC.
    """
    p = np.ascontiguousarray(p, dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    out = np.empty(3)
    rc = load().hillmj_rest_state(float(l_mtc), float(sigma), p.ctypes.data, int(kind), a.ctypes.data, out.ctypes.data)
    if rc < 0:
        raise ValueError(f"l_mtc = {l_mtc!r} m has no rest state: expected a positive MTC length")
    return float(out[0]), float(out[1]), float(out[2]), rc == 1


_COMPLETE = True
