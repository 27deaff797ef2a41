"""The MuJoCo rigs against the reference model, and their apparatus settings."""

import numpy as np
import pytest

import hillmj
from hillmj.mujoco import (
    AntagonistRig,
    CoContraction,
    IsometricApparatus,
    IsometricRig,
    LeverApparatus,
    LeverRig,
    PulleyApparatus,
    PulleyRig,
    default_rig_for,
    make_rig,
    run,
)
from hillmj.protocols import thesis_protocols

RIG_OF = {"isometric": IsometricRig, "isotonic": LeverRig, "quick_release": PulleyRig, "concentric": PulleyRig}
# acceptance thresholds: RMS of the F_MTC difference relative to F_max
LIMIT = {"isometric": 0.005, "isotonic": 0.01, "quick_release": 0.01, "concentric": 0.01}


def rms_rel(muscle, protocol, rig=None):
    rig = rig or RIG_OF[protocol.mode](muscle)
    res = run(rig, protocol)
    ref = hillmj.simulate(muscle, protocol)
    np.testing.assert_allclose(res.t, ref.t, rtol=0, atol=1e-12)
    return float(np.sqrt(np.mean((res.F_MTC - ref.F_MTC) ** 2)) / muscle.ce.f_max), res, ref


@pytest.fixture(scope="module")
def muscles():
    return {
        "start": hillmj.load_muscle("piglet_soleus", activation="start"),
        "ch7_zajac": hillmj.load_muscle("piglet_soleus", activation="ch7_zajac"),
    }


@pytest.mark.parametrize(
    "activation, protocol",
    [
        ("start", hillmj.Isometric(l_mtc_rel=1.0)),
        ("ch7_zajac", hillmj.Isometric(l_mtc_rel=0.88)),
        ("start", hillmj.Isotonic(load=10.0)),
        ("ch7_zajac", hillmj.Isotonic(load=18.0)),
        ("start", hillmj.QuickRelease(mass=0.2)),
        ("ch7_zajac", hillmj.QuickRelease(mass=1.0)),
        ("start", hillmj.Concentric(mass=0.4)),
        ("ch7_zajac", hillmj.Concentric(mass=1.4)),
    ],
    ids=lambda x: x if isinstance(x, str) else f"{x.mode}",
)
def test_ideal_rigs_reproduce_the_reference_model(muscles, activation, protocol):
    err, res, ref = rms_rel(muscles[activation], protocol)
    assert err <= LIMIT[protocol.mode] / 2, f"RMS {err:.2e} F_max"
    assert res.engine == "mujoco" and res.success
    assert res.muscle == muscles[activation] and res.protocol is protocol
    # the same experiment: phases agree except at a few samples around the transitions
    assert np.mean(res.phase != ref.phase) < 0.01
    assert [e.phase_after for e in res.events] == [e.phase_after for e in ref.events]
    for e_mj, e_ref in zip(res.events, ref.events):
        assert abs(e_mj.t - e_ref.t) <= 2e-3
    # the state agrees too, not only the force
    assert np.sqrt(np.mean((res.l_CE - ref.l_CE) ** 2)) < 1e-3 * muscles[activation].ce.l_ce_opt * 10
    # (the lever rig integrates act with Euler under implicitfast: first order in the timestep)
    assert np.abs(res.q - ref.q).max() < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("activation", ["start", "ch7_zajac"])
@pytest.mark.parametrize("mode", ["isometric", "isotonic", "quick_release", "concentric"])
def test_full_thesis_protocol_sets_agree(muscles, activation, mode):
    muscle = muscles[activation]
    rig = RIG_OF[mode](muscle)
    errors = [rms_rel(muscle, p, rig)[0] for p in thesis_protocols(mode)]
    assert max(errors) <= LIMIT[mode], errors


def test_ideal_transducer_reads_the_mtc_force(muscles):
    res = run(IsometricRig(muscles["start"]), hillmj.Isometric(l_mtc_rel=1.03))
    # (from the first step on: at t0 the soft lock has not built up its force yet)
    np.testing.assert_allclose(res.extra["transducer_force_N"][1:], res.F_MTC[1:], atol=1e-6 * 30)
    # the nearly hard lock gives way by ~1e-8 m under the full force
    np.testing.assert_allclose(res.l_MTC, 1.03 * muscles["start"].l_mtc_ref, rtol=0, atol=3e-8)


def test_realistic_transducer_is_compliant(muscles):
    m = muscles["start"]
    app = IsometricApparatus.realistic()
    res = run(IsometricRig(m, app), hillmj.Isometric())
    ideal = hillmj.simulate(m, hillmj.Isometric())
    k = app.transducer_stiffness
    # the MTC shortens by F/k while it pulls on the spring; the reading is the spring's force
    np.testing.assert_allclose(res.l_MTC - m.l_mtc_ref, -(res.F_MTC - ideal.F_MTC[0]) / k, atol=2e-6)
    np.testing.assert_allclose(res.extra["transducer_force_N"], res.F_MTC, atol=0.05)
    err = np.sqrt(np.mean((res.F_MTC - ideal.F_MTC) ** 2)) / m.ce.f_max
    assert err > 0.01  # a visible apparatus effect: the contraction is not isometric


def test_realistic_lever_and_pulley_show_apparatus_effects(muscles):
    m = muscles["start"]
    for rig, protocol in (
        (LeverRig(m, LeverApparatus.realistic()), hillmj.Isotonic(load=10.0)),
        (PulleyRig(m, PulleyApparatus.realistic()), hillmj.QuickRelease(mass=0.4)),
    ):
        res = run(rig, protocol)
        ref = hillmj.simulate(m, protocol)
        assert res.success and np.all(np.isfinite(res.F_MTC))
        err = np.sqrt(np.mean((res.F_MTC - ref.F_MTC) ** 2)) / m.ce.f_max
        assert 0.003 < err < 0.2, (type(rig).__name__, err)


def test_the_rope_pulls_the_mass_and_the_table_holds_it(muscles):
    rig = PulleyRig(muscles["start"])
    res = run(rig, hillmj.Concentric(mass=0.4))
    z = res.extra["mass_height_m"]
    lifted = res.phase == hillmj.dynamics.INERTIAL
    assert np.abs(z[~lifted]).max() < 1e-6  # on the table
    assert z[-1] > 1e-3  # lifted by the muscle
    # the rope is inextensible: the mass rises by what the MTC shortens
    np.testing.assert_allclose(z, res.l_MTC[0] - res.l_MTC, atol=1e-6)


def test_accessors_and_protocol_checks(muscles):
    rig = LeverRig(muscles["start"])
    rig.reset()
    rig.place_origin(0.06)
    rig.hill.set_equilibrium(rig.data, 0.0)
    rig.forward()
    assert rig.mtc_length() == pytest.approx(0.06)
    assert rig.mtc_velocity() == 0.0
    assert 0.0 < rig.ce_length() < rig.mtc_length()
    assert rig.activation() == pytest.approx(muscles["start"].activation.q0)
    assert rig.stimulation() == 0.0
    assert rig.mtc_force() == pytest.approx(rig.transducer_force())
    with pytest.raises(ValueError, match="Isotonic.load = 0.5 N is invalid at this length"):
        run(rig, hillmj.Isotonic(load=0.5, l_mtc_rel=1.1))
    with pytest.raises(ValueError, match="protocol Isometric cannot run on LeverRig"):
        run(rig, hillmj.Isometric())
    with pytest.raises(ValueError, match="not on the MuJoCo step grid"):
        run(rig, hillmj.Isotonic(), dt=1.5e-4)
    assert default_rig_for(hillmj.Concentric()) == "pulley"
    assert isinstance(make_rig("isometric"), IsometricRig)
    with pytest.raises(ValueError, match="unknown rig 'trampoline'"):
        make_rig("trampoline")
    with pytest.raises(ValueError, match="LeverApparatus.friction = -1"):
        LeverApparatus(friction=-1.0)


def test_antagonist_pair_co_contracts():
    rig = AntagonistRig()
    res = run(rig, CoContraction())
    flexor, extensor = res.extra["muscles"]["flexor"], res.extra["muscles"]["extensor"]
    angle = res.extra["elbow_angle_rad"]
    t = res.t
    # flexor alone flexes the elbow; adding the extensor brings it back while both pull harder
    assert angle[np.searchsorted(t, 0.85)] > angle[0] + 0.4
    assert angle[np.searchsorted(t, 1.45)] < angle[np.searchsorted(t, 0.85)] - 0.1
    both = np.searchsorted(t, 1.45)
    assert flexor.F_MTC[both] > 100 and extensor.F_MTC[both] > 100
    assert flexor.muscle.name == "mus01" and res.muscle is flexor.muscle


@pytest.mark.parametrize("name", ["isometric", "lever", "pulley", "antagonist"])
def test_native_counterpart_replaces_the_hill_muscles(name):
    import mujoco

    from hillmj.mujoco.native import native_counterpart

    rig = make_rig(name)
    model = native_counterpart(rig)
    ids = [model.actuator(n).id for n in rig.muscle_names]
    assert all(model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE for i in ids)
    assert model.ntext == 0 and model.nu == rig.model.nu and model.opt.timestep == rig.model.opt.timestep
    np.testing.assert_allclose(model.actuator_gainprm[ids, 2], [rig.muscle(n).ce.f_max for n in rig.muscle_names])
    data = mujoco.MjData(model)
    data.ctrl[ids] = 0.5
    mujoco.mj_step(model, data, nstep=100)
    assert np.all(np.isfinite(data.qpos)) and np.all(data.warning.number == 0)
