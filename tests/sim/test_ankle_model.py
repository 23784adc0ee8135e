"""Physics of one simulated cycle under the FSM impedance controller."""

import numpy as np
import pytest

from elsa_hitl.device import FSM_PUSH_OFF, FSM_SWING, Actuator, FixedController
from elsa_hitl.healthy import bundled_healthy_curves, stance_shapes
from elsa_hitl.sim.ankle_model import (
    BodyModel,
    CycleInputs,
    simulate_cycles,
)
from elsa_hitl.sim.checks import HEALTHY_PEAK_TORQUE_NM_PER_KG, HEALTHY_PUSH_OFF_ENERGY_J_PER_KG

SHAPES = stance_shapes(bundled_healthy_curves())
MASS = 75.0


def run(d=0.25, tt=7.0, tl=35.0, missed=False):
    d, tt, tl = (np.atleast_1d(np.asarray(x, float)) for x in (d, tt, tl))
    n = max(d.size, tt.size, tl.size)
    o = np.ones(n)
    inputs = CycleInputs(
        stride_s=1.8 * o,
        stance_frac=0.64 * o,
        d_plant=d * o,
        theta_trig=tt * o,
        tau_lim=tl * o,
        theta_hs=0.5 * o,
        theta_hs_next=0.5 * o,
        contact_angle=16 * o,
        progression_amp=32 * o,
        load_gain=o,
        mass_kg=MASS * o,
        missed_hs=np.full(n, missed),
    )
    return simulate_cycles(inputs, SHAPES, FixedController(), Actuator(), BodyModel())


def features(tr):
    """Independent read-out of the cycle quantities from the trajectories."""
    t = np.arange(tr.theta.shape[1]) * tr.dt
    out = {k: [] for k in ("drop", "onset", "peak_tau", "energy", "peak_vel")}
    for i in range(tr.theta.shape[0]):
        fsm = tr.fsm[i]
        po = np.flatnonzero(fsm == FSM_PUSH_OFF)
        early = t < t[po[0]]
        out["drop"].append(tr.theta[i][early].min() - tr.theta[i][0])
        out["onset"].append(t[po[0]])
        out["peak_tau"].append(tr.tau[i][po].max())
        power = -tr.tau[i][po] * np.deg2rad(tr.omega[i][po])
        out["energy"].append(np.clip(power, 0, None).sum() * tr.dt)
        out["peak_vel"].append((-tr.omega[i][po]).max())
    return {k: np.array(v) for k, v in out.items()}


def test_fsm_phases_in_order_and_swing_after_toe_off():
    tr = run()
    fsm = tr.fsm[0]
    t = np.arange(fsm.size) * tr.dt
    stance = t < tr.t_toe_off[0]
    seq = fsm[stance]
    assert seq[0] == 1 and np.all(np.diff(seq.astype(int)) >= 0)  # 1 -> 2 -> 3, never back
    assert set(np.unique(seq)) == {1, 2, 3}
    assert np.all(fsm[~stance & (t < 1.8)] == FSM_SWING)


def test_push_off_torque_never_exceeds_tau_lim_plus_spring():
    act = Actuator()
    tl = np.array([10.0, 25.0, 40.0, 60.0])
    tr = run(tl=tl, tt=np.array([3.0, 7.0, 9.0, 11.0]))
    spring = act.spring_k * np.maximum(tr.theta - act.spring_theta0, 0.0)
    po = tr.fsm == FSM_PUSH_OFF
    excess = np.where(po, tr.tau - (tl[:, None] + spring), -np.inf)
    assert excess.max() <= 1e-9
    assert po.any(axis=1).all()


def test_more_damping_gives_smaller_drop():
    f = features(run(d=np.linspace(0.0, 0.5, 6)))
    assert np.all(np.diff(f["drop"]) > 0)  # drop is negative and shrinks
    assert f["drop"][0] < -8.0 and f["drop"][-1] > -3.0


def test_higher_trigger_delays_push_off():
    f = features(run(tt=np.arange(3.0, 11.5, 1.0)))
    assert np.all(np.diff(f["onset"]) > 0)


def test_more_torque_limit_more_push_off_with_diminishing_returns():
    tl = np.arange(10.0, 61.0, 10.0)
    f = features(run(tl=tl))
    assert np.all(np.diff(f["peak_tau"]) > 0)
    assert np.all(np.diff(f["energy"]) > 0)
    # the velocity saturates at the motor's torque-speed limit: a plateau within 1 deg/s
    assert np.all(np.diff(f["peak_vel"]) >= -1.0) and f["peak_vel"][-1] > f["peak_vel"][0] + 20
    gains = np.diff(f["energy"])
    assert gains[-1] < gains[-2] < gains[-3]  # diminishing returns at the top


def test_at_max_torque_limit_push_off_stays_below_healthy():
    """Section 8.1.2: 20-30 % short of the able-bodied reference at the actuator limit."""
    f = features(run(tl=60.0))
    torque_share = f["peak_tau"][0] / (HEALTHY_PEAK_TORQUE_NM_PER_KG * MASS)
    energy_share = f["energy"][0] / (HEALTHY_PUSH_OFF_ENERGY_J_PER_KG * MASS)
    assert 0.70 <= torque_share <= 0.80
    assert 0.65 <= energy_share <= 0.85


def test_missed_heel_strike_stays_in_swing_mode():
    tr = run(missed=True)
    assert np.all(tr.fsm[0] == FSM_SWING)
    assert np.isnan(tr.t_trigger[0]) and np.isnan(tr.t_mpa[0])


@pytest.mark.parametrize("tl", [10.0, 60.0])
def test_swing_returns_to_next_heel_strike_angle(tl):
    tr = run(tl=tl)
    j = round(1.8 / tr.dt)
    assert tr.theta[0, j] == pytest.approx(0.5, abs=1e-6)
    assert abs(tr.tau[0, j]) < 1.0
