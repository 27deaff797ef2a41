"""The reconstruction methods, one signature and one result type
(``f(muscle, protocol, recording, *, alpha=..., engine=..., ...) ->``
:class:`~hillmj.reconstruction.problem.ReconstructionResult`):

=========  =====================================================================================
``ocp``    :func:`.ocp.reconstruct_ocp`: indirect optimal control (discrete adjoint, Gauss-Newton; Ch 7)
``ocp_tv`` :func:`.ocp.reconstruct_ocp_tv`: the same with a total-variation penalty instead of α∫σ²
``asm``    :func:`.asm.reconstruct_asm`: aggressive space mapping with a coarse surrogate (Ch 9)
``direct`` :func:`.direct.reconstruct_direct`: direct collocation with CasADi + IPOPT (isometric)
``rl``     :func:`.rl.reconstruct_rl`: the shipped PPO policy tracking the recording
=========  =====================================================================================

The optional dependencies (CasADi, stable-baselines3/torch) are imported only when a method
runs, so importing these modules needs neither.
"""

from .asm import reconstruct_asm
from .direct import reconstruct_direct
from .ocp import AlphaChoice, band_for, discrepancy_alpha, reconstruct_ocp, reconstruct_ocp_tv
from .rl import reconstruct_rl

__all__ = [
    "reconstruct_ocp",
    "reconstruct_ocp_tv",
    "band_for",
    "reconstruct_asm",
    "reconstruct_direct",
    "reconstruct_rl",
    "AlphaChoice",
    "discrepancy_alpha",
]
