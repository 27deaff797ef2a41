"""Converting MyoSuite's largest models: the timestep check's BLAS threads.

The wall time of :func:`hillmj.mujoco.conversion` of the models MyoSuite's own environments
build (``hillmj.myosuite.make`` converts them), with the timestep check's eigendecompositions on
one BLAS thread (what :func:`hillmj.mujoco.actuator.safe_timesteps` sets with threadpoolctl) and
on OpenBLAS's default threads; the two conversions' warnings and MJCF are compared. Needs
``myosuite`` and ``threadpoolctl``.
"""

from __future__ import annotations

import contextlib
import warnings

from timing import median_wall

IDS = ("myoHandPoseRandom-v0", "myoLegWalk-v0", "myoTorsoPoseFixed-v0")


def run() -> list[str]:
    try:
        import gymnasium as gym
        import threadpoolctl  # noqa: F401

        import hillmj.myosuite as hm
    except ImportError as exc:
        return ["### Converting MyoSuite's models", "", f"({exc.name} not installed)"]
    from hillmj.mujoco import actuator
    from hillmj.mujoco.converter import conversion

    rows = [
        "### Converting MyoSuite's models: the timestep check on one BLAS thread",
        "",
        "| environment | muscles | one BLAS thread | default BLAS threads | same result |",
        "|---|---|---|---|---|",
    ]
    one_thread = actuator._one_blas_thread
    for env_id in IDS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(env_id)
        spec = hm._native_spec(env.unwrapped)
        env.close()
        conversion(spec.copy())  # numba's and the plugin's first-use compilation out of the timing
        t_one, one = median_wall(lambda spec=spec: conversion(spec.copy()), 1)
        actuator._one_blas_thread = contextlib.nullcontext
        try:
            t_default, default = median_wall(lambda spec=spec: conversion(spec.copy()), 1)
        finally:
            actuator._one_blas_thread = one_thread
        same = one.warnings == default.warnings and one.spec.to_xml() == default.spec.to_xml()
        rows.append(
            f"| {env_id} | {len(one.muscles)} | {t_one:.1f} s | {t_default:.1f} s | {'yes' if same else 'no'} |"
        )
    return rows
