"""The compiled stance step (sim.stance_kernel) against a stored known answer.

The reference (tests/sim/stance_reference.json) was computed with the NumPy stance loop the
kernel replaced (commit e1b23a3, `ankle_stance.stance_step` and `drive_terms`), on the cycle
drive of two cohort members at the corners and the middle of the Table 5.2 box, with one heel
strike forced to be missed and, in one case, a push-off target angle the foot reaches: per
cycle, the sum and the sum of squares of the angle, velocity and torque samples, the event
times, and a digest of the state channel. The kernel does the NumPy loop's operations in the
same order (no fast-math, no fused multiply-add), and on one machine the trajectories are the
same to the last bit (checked when the reference was made). Across machines NumPy's own exp
and pow (SIMD code chosen for the CPU: the swing's release and return) differ in the last
bit, so the stored sums are compared to 1e-12 relative: far below any change of the model
(a step's arithmetic changed anywhere moves them by more than 1e-6) and far above rounding.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from elsa_hitl.device import FSM_PUSH_OFF, FSM_ROLLOVER, FSM_SWING
from elsa_hitl.healthy import bundled_healthy_curves, stance_shapes
from elsa_hitl.sim.ankle_model import CycleTrajectories, simulate_cycles
from elsa_hitl.sim.block import _plan_block
from elsa_hitl.sim.cohort import make_cohort

CASES = (
    (0, (0.0, 3.0, 10.0)),
    (0, (0.5, 11.0, 60.0)),
    (0, (0.25, 7.0, 35.0)),
    (1, (0.0, 11.0, 60.0)),
    (1, (0.5, 3.0, 10.0)),
    (1, (0.5, 3.0, 60.0)),  # with a push-off target of -8 deg (TARGET_CASE), which it reaches
)
TARGET_CASE = CASES[-1]
TARGET_DEG = -8.0
MISSED = 17  # a cycle whose heel strike is forced to be missed in every case

REFERENCE = Path(__file__).with_name("stance_reference.json")
SIGNALS = ("theta", "omega", "tau")
EVENTS = ("t_mpa", "t_trigger", "t_heel_off", "t_po_end", "t_toe_off")
RTOL = 1e-12


def trajectories(member: int, p: tuple[float, float, float]) -> CycleTrajectories:
    """The noise-free cycles of one planned block (60 cycles + lead-in and last heel strike)."""
    cfg = make_cohort(member + 1, 20260101)[member].config
    controller = cfg.controller
    if (member, p) == TARGET_CASE:
        controller = dataclasses.replace(controller, theta_tar=TARGET_DEG)
    plan = _plan_block(cfg, np.random.default_rng(7 + member), np.array(p), 3, 52)
    missed = plan.inputs.missed_hs.copy()
    missed[MISSED] = True
    inputs = dataclasses.replace(plan.inputs, missed_hs=missed)
    shapes = stance_shapes(bundled_healthy_curves())
    return simulate_cycles(inputs, shapes, controller, cfg.actuator, cfg.body)


def summary(traj: CycleTrajectories) -> dict[str, object]:
    """Per cycle (row): sum and sum of squares of each signal, the event times (NaN as None),
    and the SHA-256 of the state channel."""
    out: dict[str, object] = {}
    for name in SIGNALS:
        x = getattr(traj, name)
        out[f"{name}_sum"] = x.sum(axis=1).tolist()
        out[f"{name}_sumsq"] = (x * x).sum(axis=1).tolist()
    for name in EVENTS:
        out[name] = [None if np.isnan(v) else float(v) for v in getattr(traj, name)]
    out["fsm_sha256"] = hashlib.sha256(np.ascontiguousarray(traj.fsm).tobytes()).hexdigest()
    return out


def case_key(member: int, p: tuple[float, float, float]) -> str:
    """The reference file's key of a case."""
    return f"{member}:{p[0]:g},{p[1]:g},{p[2]:g}"


@pytest.fixture(scope="module")
def reference() -> dict[str, dict[str, object]]:
    data: dict[str, dict[str, object]] = json.loads(REFERENCE.read_text())
    return data


@pytest.mark.parametrize(("member", "p"), CASES)
def test_stance_kernel_reproduces_the_numpy_loop(
    member: int, p: tuple[float, float, float], reference: dict[str, dict[str, object]]
) -> None:
    got, want = summary(trajectories(member, p)), reference[case_key(member, p)]
    assert got["fsm_sha256"] == want["fsm_sha256"]
    for name in EVENTS:
        g = np.array(got[name], dtype=float)
        w = np.array(want[name], dtype=float)
        np.testing.assert_allclose(g, w, rtol=RTOL, atol=1e-12, equal_nan=True, err_msg=name)
    for name in SIGNALS:
        for stat in ("sum", "sumsq"):
            key = f"{name}_{stat}"
            g, w = np.array(got[key]), np.array(want[key])
            scale = np.abs(w).max()  # sums of signed samples can cancel: relative to the largest
            np.testing.assert_allclose(g, w, rtol=RTOL, atol=RTOL * scale, err_msg=key)


def test_a_changed_step_is_caught(reference: dict[str, dict[str, object]]) -> None:
    """The tolerance is no blind spot: one sample of one cycle moved by 1e-6 deg fails it."""
    member, p = CASES[2]
    traj = trajectories(member, p)
    theta = traj.theta.copy()
    theta[5, 300] += 1e-6
    got = summary(dataclasses.replace(traj, theta=theta))
    want = np.array(reference[case_key(member, p)]["theta_sum"])
    assert not np.allclose(got["theta_sum"], want, rtol=RTOL, atol=RTOL * np.abs(want).max())


def test_the_cases_cover_every_phase() -> None:
    """The known answer is only as good as what it exercises: every FSM phase, the heel lift,
    the target angle reached in push-off and the missed heel strike's hold."""
    seen = {"rollover": 0, "push_off": 0, "heel_off": 0, "target": 0}
    for member, p in CASES:
        tr = trajectories(member, p)
        stance = tr.fsm[:, :200]
        seen["rollover"] += int(np.any(stance == FSM_ROLLOVER))
        seen["push_off"] += int(np.any(tr.fsm == FSM_PUSH_OFF))
        seen["heel_off"] += int(np.isfinite(tr.t_heel_off).sum() > 0)
        target = TARGET_DEG if (member, p) == TARGET_CASE else -15.0
        seen["target"] += int(np.any((tr.theta == target) & (tr.fsm == FSM_PUSH_OFF)))
        # the missed heel strike stays in swing mode through its stance, holding position
        assert np.all(tr.fsm[MISSED, :100] == FSM_SWING)
        assert np.isnan(tr.t_trigger[MISSED])
    assert all(v > 0 for v in seen.values()), seen


def test_the_kernel_interpolates_as_numpy() -> None:
    """The drive terms' interpolation equals np.interp to the bit: between grid points, at
    them, at both ends, and with the interval searched forward from a stale guess."""
    from elsa_hitl.sim import stance_kernel as kernel

    shapes = stance_shapes(bundled_healthy_curves())
    xp, fp = shapes.u, shapes.load_share
    slope = np.append((fp[1:] - fp[:-1]) / (xp[1:] - xp[:-1]), np.nan)
    rng = np.random.default_rng(3)
    x = np.sort(np.concatenate([rng.random(500), xp[::37], [0.0, 1.0]]))
    k, got = 0, []
    for v in x:
        k = kernel._interval(v, xp, k)
        got.append(kernel._interp(v, k, xp, fp, slope))
    np.testing.assert_array_equal(np.array(got), np.interp(x, xp, fp))
    assert kernel._interval(0.5, xp, xp.size - 1) == np.searchsorted(xp, 0.5, side="right") - 1
