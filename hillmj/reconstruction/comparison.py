"""The adjoint method beside the direct one on a recording (``hillmj ocp``), and at the thesis'
ten isometric lengths on synthetic recordings: the Table 7.1 layout (thesis Ch 7.5)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..params import Muscle
from ..protocols import ISOMETRIC_LENGTHS, Isometric
from ..recordings import Recording
from ..targets import synthesize
from .engines import ForwardModel, ReferenceForwardModel, forward_model
from .errors import reach_warnings
from .methods import reconstruct_direct, reconstruct_ocp
from .problem import ObjectiveTerms, ReconstructionResult, evaluate_truth, internal_grid

__all__ = ["adjoint_and_direct", "LengthStudy", "thesis_lengths"]

Warn = Callable[[str], None]


def adjoint_and_direct(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float,
    ocp_options: Mapping[str, Any] | None = None,
    direct_options: Mapping[str, Any] | None = None,
    engine: ForwardModel | None = None,
    through_rig: bool = False,
    warn: Warn | None = None,
) -> list[ReconstructionResult]:
    """The adjoint reconstruction and, with ``direct_options`` (a mapping, possibly empty), the
    direct one, both replayed on ``engine`` (default: the reference model).

    Args:
        ocp_options, direct_options: keyword arguments of
            :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp` and
            :func:`~hillmj.reconstruction.methods.direct.reconstruct_direct`.
        through_rig: optimise the adjoint method through the engine's MuJoCo rig
            (:class:`~hillmj.reconstruction.mujoco_engine.MujocoSystem`).
        warn: receives each warning text (the target partly out of reach) as it arises.

    Raises:
        ValueError: ``through_rig`` without a MuJoCo engine.
        NotImplementedError: the direct method on a concentric recording.
    """
    system = None
    if through_rig:
        if engine is None:
            raise ValueError("--through-rig needs --engine mujoco")
        from .mujoco_engine import MujocoSystem

        system = MujocoSystem(muscle, protocol, recording.t, forward=engine)
    runs = [(reconstruct_ocp, {**(ocp_options or {}), "system": system})]
    if direct_options is not None:
        runs.append((reconstruct_direct, dict(direct_options)))
    results = []
    for method, options in runs:
        result, texts = reach_warnings(method, muscle, protocol, recording, alpha=alpha, engine=engine, **options)
        for text in texts:
            if warn is not None:
                warn(text)
        results.append(result)
    return results


@dataclass(frozen=True, eq=False)
class LengthStudy:
    """Reconstructions of synthetic isometric recordings at the thesis lengths (Table 7.1).

    Attributes:
        muscle: the muscle; alpha: α.
        lengths: l_MTC/l_ref of the rows.
        results: per length, the adjoint result and (if run) the direct one.
        recordings: per length, the synthetic recording (σ̄ = 1 on [0.1, 1.1) s, noise).
        truth: per length, J of the true σ̄ replayed on the reference model (the thesis' "direct
            model output" column).
    """

    muscle: Muscle
    alpha: float
    lengths: tuple[float, ...]
    results: Mapping[float, list[ReconstructionResult]]
    recordings: Mapping[float, Recording]
    truth: Mapping[float, ObjectiveTerms]

    @property
    def with_direct(self) -> bool:
        return any(len(r) > 1 for r in self.results.values())


def thesis_lengths(
    muscle: Muscle,
    *,
    alpha: float,
    ocp_options: Mapping[str, Any] | None = None,
    direct_options: Mapping[str, Any] | None = None,
    synthetic: Mapping[str, Any] | None = None,
    engine: str = "reference",
    engine_options: Mapping[str, Any] | None = None,
    through_rig: bool = False,
    warn: Warn | None = None,
    progress: Callable[[str], None] | None = None,
) -> LengthStudy:
    """:func:`adjoint_and_direct` on a twin-experiment recording at each of the ten thesis lengths.

    Args:
        muscle, alpha, ocp_options, direct_options, through_rig, warn: as :func:`adjoint_and_direct`.
        synthetic: keyword arguments of :func:`hillmj.targets.synthesize` (``seed``,
            ``sample_rate``, noise levels).
        engine, engine_options: the replay engine by name (``"reference"``: the methods'
            default) and its options (:func:`~hillmj.reconstruction.engines.forward_model`).
        progress: receives one line per length (its J and wall times) when it is done.
    """
    synthetic = dict(synthetic or {})
    seed = synthetic.pop("seed", 0)
    results, recordings, truth = {}, {}, {}
    for rel in ISOMETRIC_LENGTHS:
        proto = Isometric(l_mtc_rel=rel)
        rec = synthesize(muscle, proto, seed, **synthetic)
        grid = internal_grid(rec.t)[0]  # what the methods optimise on
        model = None if engine == "reference" else forward_model(engine, muscle, proto, grid, **(engine_options or {}))
        res = adjoint_and_direct(muscle, proto, rec, alpha=alpha, ocp_options=ocp_options,
                                 direct_options=direct_options, engine=model, through_rig=through_rig, warn=warn)  # fmt: skip
        results[rel], recordings[rel] = res, rec
        # the thesis' last column: the model driven by the true stimulation σ̄
        truth[rel] = evaluate_truth(ReferenceForwardModel(muscle, proto, rec.t), rec, rec.force, alpha, 1.0)[1]
        if progress is not None:
            progress(f"{rel:g} l_ref: " + ", ".join(f"{r.method} J = {r.objective.total:.5g} ({r.wall_time_s:.2f} s)"
                                                   for r in res))  # fmt: skip
    return LengthStudy(muscle, float(alpha), tuple(ISOMETRIC_LENGTHS), results, recordings, truth)
