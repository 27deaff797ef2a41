"""The experiment behind a recording: muscle, isometric length or lifted mass, from arguments,
else from the recording's sidecar."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..params import Muscle
from ..presets import apply_parameters, load_muscle
from ..protocols import Concentric, Isometric, Prescribed
from ..recordings import Recording, RecordingError
from .muscle_ocp import MODE_NAMES

__all__ = ["ReconstructionSetup", "setup_for", "muscle_for"]


@dataclass(frozen=True)
class ReconstructionSetup:
    """The experiment a recording comes from.

    Attributes:
        muscle: the model muscle used to reconstruct.
        mode: ``"isometric"`` (force recording), ``"concentric"`` (MTC length recording) or
            ``"prescribed"`` (force recording along a recorded MTC length).
        protocol: :class:`hillmj.Isometric` (MTC length), :class:`hillmj.Concentric` (mass,
            initial length) or :class:`hillmj.Prescribed` (the length column); its stimulation
            is what is reconstructed and is not used.
    """

    muscle: Muscle
    mode: str
    protocol: Isometric | Concentric | Prescribed


def setup_for(
    recording: Recording,
    muscle: Muscle | None = None,
    *,
    mode: str | None = None,
    l_mtc: float | None = None,
    mass: float | None = None,
) -> ReconstructionSetup:
    """Resolve muscle and experiment from the arguments, falling back to the recording's sidecar.

    Args:
        recording: the recording (its ``meta`` holds the sidecar).
        muscle: the model muscle (default: the sidecar's ``preset``/``activation``, else
            piglet_soleus with its default activation).
        mode: ``"isometric"``, ``"concentric"`` or ``"prescribed"`` (the MTC follows the
            recording's l_mtc_m, the force is tracked; default: sidecar, else by the columns).
        l_mtc: MTC length [m] (isometric) or initial length (concentric; default: sidecar
            ``l_mtc``/``l_mtc_rel``, else the first recorded length).
        mass: lifted mass [kg] (concentric; default: sidecar ``mass``).

    Raises:
        RecordingError: the mode, MTC length or mass cannot be determined, or the tracked
            column is missing.
        ValueError: unknown preset or activation in the sidecar.
    """
    where = recording.source or "recording"
    mode = mode or recording.mode
    if mode not in MODE_NAMES:
        raise RecordingError(f"{where}: mode {mode!r} is invalid: expected one of {', '.join(MODE_NAMES)}")
    if muscle is None:
        muscle = muscle_for(recording)
    recording.output(mode)  # the tracked column must exist
    t_span = (float(recording.t[0]), float(recording.t[-1]))
    if mode == "prescribed":
        if recording.l_mtc is None:
            raise RecordingError(f"{where}: a prescribed experiment follows the l_mtc_m column, which is missing")
        if l_mtc is not None or mass is not None:
            raise RecordingError(
                f"{where}: a prescribed experiment takes its MTC length from the l_mtc_m column: expected no "
                "--l-mtc or --mass"
            )
        return ReconstructionSetup(muscle, mode, Prescribed(recording.t, recording.l_mtc))
    length = l_mtc if l_mtc is not None else _meta_number(recording, "l_mtc", "m")
    rel = None if length is not None else _meta_number(recording, "l_mtc_rel", "× l_mtc_ref")
    if mode == "isometric":
        if length is None and rel is None:
            raise RecordingError(f"{where}: the MTC length is unknown; pass --l-mtc or add l_mtc to the sidecar")
        where_len = {"l_mtc": float(length)} if length is not None else {"l_mtc_rel": rel}
        return ReconstructionSetup(muscle, mode, Isometric(t_span=t_span, **where_len))
    m = mass if mass is not None else _meta_number(recording, "mass", "kg")
    if m is None:
        raise RecordingError(f"{where}: the lifted mass is unknown; pass --mass or add mass to the sidecar")
    if length is None and rel is None:
        length = float(recording.l_mtc[0])  # the mass rests on the table at the start
    where_len = {"l_mtc": float(length)} if length is not None else {"l_mtc_rel": rel}
    return ReconstructionSetup(muscle, mode, Concentric(mass=float(m), t_span=t_span, **where_len))


def muscle_for(
    recording: Recording | None,
    preset: str | None = None,
    activation: str | None = None,
    parameters: Mapping[str, float] | None = None,
    origin: str = "parameters",
    **overrides,
) -> Muscle:
    """The model muscle for a recording (or, with None, for no recording): ``preset`` (else the
    sidecar's, else piglet_soleus) with ``activation`` (else the sidecar's when the preset is the
    sidecar's too), then the values of a parameter file ``parameters``
    (:func:`hillmj.presets.apply_parameters`, errors naming ``origin``), then the flat-named
    ``overrides`` (``--set``). Precedence: preset < sidecar < parameter file < overrides.

    Raises:
        ValueError: an unknown preset, activation or parameter, naming the sidecar or the file
            when the bad value came from there.
    """
    meta = recording.meta if recording is not None else {}
    if preset is None:
        preset = meta.get("preset", "piglet_soleus")
        sidecar_activation = meta.get("activation") if activation is None else None
        # the sidecar's own choice on its own first, so that an error is blamed on whoever made it
        try:
            load_muscle(preset, activation=sidecar_activation)
        except ValueError as exc:
            raise ValueError(f"{recording.source or 'recording'} (sidecar): {exc}") from None
        activation = activation or sidecar_activation
    form = overrides.pop("hatze_form", None)
    muscle = load_muscle(preset, activation=activation, **({} if form is None else {"hatze_form": form}))
    if parameters:
        muscle = apply_parameters(muscle, parameters, origin)
    return muscle.with_parameters(**overrides) if overrides else muscle


def _meta_number(recording: Recording, key: str, unit: str) -> float | None:
    value = recording.meta.get(key)
    if value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):  # JSON integers are unbounded
        number = float("nan")
    if not np.isfinite(number) or number <= 0:
        raise RecordingError(
            f"{recording.source or 'recording'} (sidecar): {key} = {value!r} is invalid: expected a positive number [{unit}]"
        )
    return number
