"""Options shared by several subcommands, and their translation into library objects."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..io import read_muscle_parameters
from ..params import Muscle
from ..presets import list_presets, split_parameters
from ..protocols import Concentric, Isometric, Prescribed, make_protocol
from ..reconstruction.engines import ENGINES, forward_model
from ..reconstruction.experiment import muscle_for, setup_for
from ..reconstruction.problem import internal_grid
from ..recordings import read_recording
from ..stimulation import Stimulation
from ..targets import synthesize


def number_or(keyword: str):
    """An argparse ``type``: a float, or the word ``keyword`` (e.g. ``--alpha auto``)."""

    def parse(text: str) -> float | str:
        if text == keyword:
            return text
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number or {keyword!r}") from None

    return parse


PARAMETER_FILE_HELP = (
    "one muscle's parameters: JSON {name: value} or CSV name,value, by the flat names --set takes (activation ones "
    "included), l_mtc_ref, OpenSim's names and pennation [rad] (folded into f_max and l_ce_opt), and preset, "
    "activation, hatze_form; hillmj estimate fit writes one (params.json). Precedence: preset < sidecar < --params "
    "< --set (--preset/--activation/--hatze-form win over the file's)"
)


def add_muscle_options(p: argparse.ArgumentParser, from_recording: bool = False) -> None:
    """``--preset``, ``--activation``, ``--hatze-form``, ``--params``, ``--set``. With
    ``from_recording``, the preset and activation default to the recording's sidecar (see
    :func:`muscle_from_args`)."""
    g = p.add_argument_group("muscle")
    default = "the recording's sidecar, else piglet_soleus" if from_recording else "piglet_soleus"
    g.add_argument(
        "--preset",
        default=None,
        choices=sorted(list_presets()),
        help=f"base muscle (default: a --params file's, else {default})",
    )
    g.add_argument(
        "--activation",
        default=None,
        help="activation variant: hatze, zajac, model1..model5b, start, ch7_zajac, ch7_hatze (piglet) or haeufle (mus01)"
        + ("; default: the sidecar's when the preset is too" if from_recording else ""),
    )
    g.add_argument(
        "--hatze-form", choices=("compact", "gamma"), default=None, help="Hatze ODE form (default compact, Eq 3.5)"
    )
    g.add_argument("--params", metavar="FILE", default=None, help=PARAMETER_FILE_HELP)
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter by its flat name, e.g. --set l_see0=0.040 --set l_mtc_ref=0.06155",
    )


def muscle_overrides(args: argparse.Namespace) -> dict[str, float | str]:
    """The parameter overrides of ``--set NAME=VALUE`` and ``--hatze-form``."""
    overrides: dict[str, float | str] = {}
    for item in args.set:
        if "=" not in item:
            raise ValueError(f"--set {item!r} is invalid: expected NAME=VALUE")
        name, value = item.split("=", 1)
        try:
            overrides[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--set {item!r} is invalid: {value!r} is not a number") from None
    if args.hatze_form:
        overrides["hatze_form"] = args.hatze_form
    return overrides


def check_params_option(args: argparse.Namespace) -> None:
    """Refuse ``--params NAMES`` where a command's ``--params`` used to name the parameters to fit
    or analyse (``params_renamed_to``: the option that does now), before any work."""
    path, renamed = getattr(args, "params", None), getattr(args, "params_renamed_to", None)
    if path and renamed and not Path(path).is_file() and Path(path).suffix.lower() not in (".json", ".csv"):
        raise ValueError(
            f"--params {path!r} looks like parameter names, but --params now reads a parameter file (JSON or CSV): "
            f"use {renamed} {path}"
        )


def parameter_file(args: argparse.Namespace) -> tuple[dict[str, str], dict[str, float], str]:
    """(base choices, values, origin) of ``--params FILE`` (:func:`hillmj.presets.split_parameters`);
    nothing without the option."""
    check_params_option(args)
    path = getattr(args, "params", None)
    if path is None:
        return {}, {}, ""
    origin = f"--params {path}"
    base, values = split_parameters(read_muscle_parameters(path), origin)
    return base, values, origin


def muscle_choices(args: argparse.Namespace) -> dict:
    """The muscle options as keyword arguments of :func:`hillmj.reconstruction.experiment.muscle_for`
    (``preset``, ``activation``, ``parameters``, ``origin`` and the ``--set`` overrides): the
    command line's choices win over the parameter file's, ``--set`` over its values."""
    base, values, origin = parameter_file(args)
    overrides = muscle_overrides(args)
    if "hatze_form" not in overrides and "hatze_form" in base:
        overrides["hatze_form"] = base["hatze_form"]
    return {"preset": args.preset or base.get("preset"), "activation": args.activation or base.get("activation"),
            "parameters": values, "origin": origin, **overrides}  # fmt: skip


def muscle_from_args(args: argparse.Namespace, recording=None) -> Muscle:
    """The muscle of the options: the preset (``--preset``, else the ``--params`` file's, else
    with a ``recording`` its sidecar's, else piglet_soleus) and activation, then the file's values
    (:func:`hillmj.presets.apply_parameters`), then ``--set``."""
    return muscle_for(recording, **muscle_choices(args))


def add_mass_option(group, help_text: str) -> None:
    """``--mass`` in kg, one spelling on every command (``--mass-kg``, the old spelling of
    reconstruct, ocp and asm, still parses, unlisted)."""
    group.add_argument("--mass", type=float, default=None, help=help_text)
    group.add_argument("--mass-kg", dest="mass", type=float, default=None, help=argparse.SUPPRESS)


def add_protocol_options(p: argparse.ArgumentParser) -> None:
    """The experiment options shared by ``simulate`` and ``video``."""
    g = p.add_argument_group("protocol")
    g.add_argument("--l-mtc-rel", type=float, default=None, help="initial MTC length / l_mtc_ref")
    g.add_argument("--l-mtc", type=float, default=None, help="initial MTC length [m] (overrides --l-mtc-rel)")
    g.add_argument("--load", type=float, default=None, help="isotonic load F_ext [N]")
    add_mass_option(g, "quick-release / concentric mass [kg]")
    g.add_argument(
        "--t-on", type=float, default=None, help="stimulation onset [s] (isometric: 0.1; isotonic 0.1; concentric 0.5)"
    )
    g.add_argument("--t-off", type=float, default=None, help="stimulation end [s] (isometric; isotonic: --t-ramp)")
    g.add_argument("--sigma", type=float, default=1.0, help="stimulation amplitude in [0, 1] (default 1)")
    g.add_argument("--t-release", type=float, default=None, help="quick-release time [s] (default 0.2)")
    g.add_argument("--t-ramp", type=float, default=None, help="isotonic: end of stimulation and ramp start [s] (1.1)")
    g.add_argument("--v-ramp", type=float, default=None, help="isotonic ramp velocity [m/s] (0.05)")
    g.add_argument("--t-end", type=float, default=None, help="end of the window [s]")
    g.add_argument("--length", metavar="FILE", default=None,
                   help="prescribed: the MTC length trajectory, a CSV with time_s and l_mtc_m (a recording's), "
                        "uniformly sampled; stimulation σ on [--t-on, --t-off) (default 0.1, 1.1 s)")  # fmt: skip
    g.add_argument(
        "--smoothing",
        type=int,
        default=None,
        metavar="SAMPLES",
        help="prescribed: Savitzky-Golay window of the length (odd; default: chosen from its noise)",
    )


def protocol_from_args(args: argparse.Namespace):
    """The protocol object the options describe (shared with the MuJoCo engine)."""
    if (args.mode == "prescribed") != (args.length is not None):
        raise ValueError("--mode prescribed and --length FILE go together: the length trajectory the MTC follows")
    if args.mode == "prescribed":
        rec = read_recording(args.length)
        if rec.l_mtc is None:
            raise ValueError(f"--length {args.length}: the file has no l_mtc_m column")
        t_end = args.t_end if args.t_end is not None else float(rec.t[-1])
        t_on = 0.1 if args.t_on is None else args.t_on
        t_off = 1.1 if args.t_off is None else args.t_off
        return Prescribed(rec.t, rec.l_mtc, stimulation=Stimulation.pulse(t_on, t_off, amplitude=args.sigma),
                          t_span=(float(rec.t[0]), t_end), window=args.smoothing)  # fmt: skip
    opts: dict = {}
    if args.l_mtc is not None:
        opts["l_mtc"] = args.l_mtc
    elif args.l_mtc_rel is not None:
        opts["l_mtc_rel"] = args.l_mtc_rel
    mode = args.mode
    amp = args.sigma
    proto = make_protocol(mode, **opts)
    t0 = proto.t_span[0]
    t_end = args.t_end if args.t_end is not None else proto.t_span[1]
    changes: dict = {"t_span": (t0, t_end)}
    if mode == "isometric":
        t_on = 0.1 if args.t_on is None else args.t_on
        t_off = 1.1 if args.t_off is None else args.t_off
        changes["stimulation"] = Stimulation.pulse(t_on, t_off, amplitude=amp)
    elif mode == "isotonic":
        changes["load"] = 10.0 if args.load is None else args.load
        if args.t_on is not None:
            changes["t_stim"] = args.t_on
        if args.t_ramp is not None:
            changes["t_ramp"] = args.t_ramp
        if args.v_ramp is not None:
            changes["v_ramp"] = args.v_ramp
        t_stim = changes.get("t_stim", proto.t_stim)
        t_ramp = changes.get("t_ramp", proto.t_ramp)
        changes["stimulation"] = Stimulation.pulse(t_stim, t_ramp, amplitude=amp)
    elif mode == "quick_release":
        if args.mass is not None:
            changes["mass"] = args.mass
        if args.t_release is not None:
            changes["t_release"] = args.t_release
        changes["stimulation"] = Stimulation.constant(amp)
    else:
        if args.mass is not None:
            changes["mass"] = args.mass
        t_stim = args.t_on if args.t_on is not None else proto.t_stim
        changes["t_stim"] = t_stim
        changes["stimulation"] = Stimulation.step(t_stim, amplitude=amp)
    return dataclasses.replace(proto, **changes)


# ------------------------------------------------------------------------------------------
# MuJoCo rigs (simulate, video)

RIGS = ("isometric", "lever", "pulley")


def add_mujoco_options(p: argparse.ArgumentParser, rigs=RIGS) -> None:
    """Options of the MuJoCo engine (``hillmj simulate``, ``hillmj video``)."""
    g = p.add_argument_group("MuJoCo engine")
    g.add_argument(
        "--rig",
        default=None,
        choices=rigs,
        help="MJCF rig (default: isometric for isometric, lever for isotonic, pulley for quick_release/concentric)",
    )
    g.add_argument(
        "--apparatus",
        default="ideal",
        choices=("ideal", "realistic"),
        help="apparatus setting: ideal reproduces the reference model (default: %(default)s)",
    )
    g.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep [s] (default: the rig's)")
    g.add_argument(
        "--integrator",
        default=None,
        choices=("euler", "rk4", "implicit", "implicitfast"),
        help="MuJoCo integrator (default: the rig's)",
    )


def rig_from_args(args: argparse.Namespace, muscle, protocol):
    """The MuJoCo rig the options describe, for ``muscle`` (imports MuJoCo lazily)."""
    from ..mujoco import apparatus_for, default_rig_for, make_rig

    name = args.rig or default_rig_for(protocol)
    return make_rig(
        name,
        muscle,
        apparatus_for(name, args.apparatus),
        timestep=args.timestep,
        integrator=args.integrator,
    )


# ------------------------------------------------------------------------------------------
# recordings and experiments (ocp, asm)


def add_recording_options(p: argparse.ArgumentParser) -> None:
    """The recording and experiment options of ``ocp`` and ``asm``."""
    p.add_argument(
        "recording", nargs="?", help="CSV with time_s and force_N (isometric) or l_mtc_m (concentric); optional sigma"
    )
    g = p.add_argument_group("experiment (default for a recording: its sidecar)")
    g.add_argument("--mode", default=None, choices=("isometric", "concentric", "prescribed"),
                   help="default: the sidecar's, else isometric; prescribed: the MTC follows the recording's l_mtc_m "
                        "and its force is tracked")  # fmt: skip
    g.add_argument(
        "--l-mtc", type=float, default=None, help="MTC length [m] (isometric) or initial length (concentric)"
    )
    g.add_argument("--l-mtc-rel", type=float, default=None,
                   help="the same in units of l_mtc_ref (synthetic default 1.0 isometric, 0.97 concentric)")  # fmt: skip
    add_mass_option(g, "lifted mass [kg] for --mode concentric (synthetic: 0.1)")
    g.add_argument("--engine", default="reference", choices=ENGINES,
                   help="forward model for the replay (default: %(default)s)")  # fmt: skip
    g.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep [s] for --engine mujoco")
    s = p.add_argument_group("synthetic recording (twin experiment, MODEL.md §5)")
    s.add_argument("--synthetic", action="store_true",
                   help="generate the recording from the model: σ = 1 on [0.1, 1.1) s in [0, 1.6] s (isometric) or "
                        "σ = 1 from 0.034 s in [0, 0.5] s (concentric)")  # fmt: skip
    s.add_argument("--noise", type=float, default=None, help="noise std (default 0.05 N or 5 µm)")
    s.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    s.add_argument("--rate-hz", type=float, default=500.0, help="sampling rate (default 500)")
    add_muscle_options(p, from_recording=True)


def experiment_from_args(args: argparse.Namespace, muscle):
    """The Isometric/Concentric protocol of a synthetic recording (with its true stimulation)."""
    if args.mode == "prescribed":
        raise ValueError(
            "--synthetic makes isometric or concentric recordings: a prescribed one needs a RECORDING.csv "
            "with its l_mtc_m column (hillmj simulate --mode prescribed --length FILE makes one)"
        )
    if args.mode in (None, "isometric"):
        opts = {"l_mtc": args.l_mtc} if args.l_mtc is not None else {"l_mtc_rel": args.l_mtc_rel or 1.0}
        return Isometric(**opts)
    opts = {"l_mtc": args.l_mtc} if args.l_mtc is not None else {"l_mtc_rel": args.l_mtc_rel or 0.97}
    mass = 0.1 if args.mass is None else args.mass
    return Concentric(mass=mass, t_stim=0.034, t_span=(0.0, 0.5), **opts)


def synthetic_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`hillmj.targets.synthesize` the options ask for."""
    noise = {} if args.noise is None else {"force_noise": args.noise, "length_noise": args.noise}
    return {"seed": args.seed, "sample_rate": args.rate_hz, **noise}


def synthetic_from_args(args: argparse.Namespace, muscle, protocol):
    """The twin-experiment recording of the options."""
    opts = synthetic_options(args)
    return synthesize(muscle, protocol, opts.pop("seed"), **opts)


def recording_from_args(args: argparse.Namespace):
    """(muscle, protocol, recording): read (experiment from the options, else the sidecar) or
    synthesised."""
    if args.synthetic == (args.recording is not None):
        raise ValueError("give either a RECORDING.csv or --synthetic")
    if args.synthetic:
        muscle = muscle_from_args(args)
        protocol = experiment_from_args(args, muscle)
        return muscle, protocol, synthetic_from_args(args, muscle, protocol)
    rec = read_recording(args.recording)
    for text in rec.warnings:
        print(f"hillmj: warning: {text}", file=sys.stderr)
    muscle = muscle_from_args(args, rec)
    l_mtc = (
        args.l_mtc
        if args.l_mtc is not None
        else (None if args.l_mtc_rel is None else args.l_mtc_rel * muscle.l_mtc_ref)
    )
    setup = setup_for(rec, muscle, mode=args.mode, l_mtc=l_mtc, mass=args.mass)
    return muscle, setup.protocol, rec


def engine_options(args: argparse.Namespace) -> dict:
    """The options of the replay engine (``--timestep`` for MuJoCo)."""
    if args.timestep is None:
        return {}
    if args.engine != "mujoco":
        raise ValueError("--timestep needs --engine mujoco")
    return {"timestep": args.timestep}


def engine_from_args(args: argparse.Namespace, muscle, protocol, t):
    """The replay engine (None: the methods' default, the reference model), on the grid the
    methods optimise a recording with sample times ``t`` on."""
    opts = engine_options(args)
    if args.engine == "reference":
        return None
    return forward_model(args.engine, muscle, protocol, internal_grid(t)[0], **opts)
