"""Options shared by several subcommands."""

from __future__ import annotations

import argparse
import dataclasses

from ..params import Muscle
from ..presets import list_presets, load_muscle
from ..protocols import make_protocol
from ..stimulation import Stimulation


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


def add_muscle_options(p: argparse.ArgumentParser, from_recording: bool = False) -> None:
    """``--preset``, ``--activation``, ``--hatze-form``, ``--set``. With ``from_recording``, the
    preset and activation default to the recording's sidecar (see :func:`muscle_from_args`)."""
    g = p.add_argument_group("muscle")
    default = "the recording's sidecar, else piglet_soleus" if from_recording else "%(default)s"
    g.add_argument(
        "--preset",
        default=None if from_recording else "piglet_soleus",
        choices=sorted(list_presets()),
        help=f"base muscle (default: {default})",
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
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter by its flat name, e.g. --set l_see0=0.040 --set l_mtc_ref=0.06155",
    )


def muscle_from_args(args: argparse.Namespace, recording=None) -> Muscle:
    """The muscle of the options; with a ``recording``, a missing ``--preset`` is taken from its
    sidecar (:func:`hillmj.reconstruct.muscle_for`), else piglet_soleus."""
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
    if recording is not None:
        from ..reconstruct import muscle_for

        return muscle_for(recording, args.preset, args.activation, **overrides)
    return load_muscle(args.preset or "piglet_soleus", activation=args.activation, **overrides)


def add_protocol_options(p: argparse.ArgumentParser) -> None:
    """The experiment options shared by ``simulate`` and ``video``."""
    g = p.add_argument_group("protocol")
    g.add_argument("--l-mtc-rel", type=float, default=None, help="initial MTC length / l_mtc_ref")
    g.add_argument("--l-mtc", type=float, default=None, help="initial MTC length [m] (overrides --l-mtc-rel)")
    g.add_argument("--load", type=float, default=None, help="isotonic load F_ext [N]")
    g.add_argument("--mass", type=float, default=None, help="quick-release / concentric mass [kg]")
    g.add_argument(
        "--t-on", type=float, default=None, help="stimulation onset [s] (isometric: 0.1; isotonic 0.1; concentric 0.5)"
    )
    g.add_argument("--t-off", type=float, default=None, help="stimulation end [s] (isometric; isotonic: --t-ramp)")
    g.add_argument("--sigma", type=float, default=1.0, help="stimulation amplitude in [0, 1] (default 1)")
    g.add_argument("--t-release", type=float, default=None, help="quick-release time [s] (default 0.2)")
    g.add_argument("--t-ramp", type=float, default=None, help="isotonic: end of stimulation and ramp start [s] (1.1)")
    g.add_argument("--v-ramp", type=float, default=None, help="isotonic ramp velocity [m/s] (0.05)")
    g.add_argument("--t-end", type=float, default=None, help="end of the window [s]")


def protocol_from_args(args: argparse.Namespace):
    """The protocol object the options describe (shared with the MuJoCo engine)."""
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
