"""The compiled stance step (sim.stance_kernel) against a stored known answer.

The digests below were computed with the NumPy stance loop the kernel replaced (commit
e1b23a3, `ankle_stance.stance_step`), on the cycle drive of two cohort members at the corners
and the middle of the Table 5.2 box, with one heel strike forced to be missed and, in one
case, a push-off target angle the foot reaches. The kernel must
reproduce those trajectories to the last bit: the same operations in the same order, element
by element (no fast-math, no fused multiply-add)."""

from __future__ import annotations

import dataclasses
import hashlib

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

DIGESTS = {
    (0, (0.0, 3.0, 10.0)): "73d77bae66be92f2f8a1bb1a107270f6ac1c31c0ee65a0997051d1aad6f6e24a",
    (0, (0.5, 11.0, 60.0)): "8463c61116afe9e7bb3afeaa389e8356bd24e4ab778e9fa28c70111103b46d9c",
    (0, (0.25, 7.0, 35.0)): "3ee248ebb33747a5431b783b28d94088f4b0c2a1581997b37fa0275edbfa1fa8",
    (1, (0.0, 11.0, 60.0)): "e09ed94e1d8a0c5817ef204aca77e25084b25b88613c7e74a8eaa236452fc0f7",
    (1, (0.5, 3.0, 10.0)): "dd4f66d99b0af05dcd05d09f841cc3a7fefdc0c2a2e6952ab2cc560d63f4b9c0",
    (1, (0.5, 3.0, 60.0)): "4eaca56b9f8c1913b2e320450a8aff7bd01e02e07f97b385dbda56f7b0617629",
}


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


def digest(traj: CycleTrajectories) -> str:
    """SHA-256 of every array of the trajectories, in field order."""
    h = hashlib.sha256()
    for f in dataclasses.fields(traj):
        value = getattr(traj, f.name)
        if isinstance(value, np.ndarray):
            h.update(f.name.encode())
            h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize(("member", "p"), CASES)
def test_stance_kernel_reproduces_the_numpy_loop_bit_for_bit(
    member: int, p: tuple[float, float, float]
) -> None:
    assert digest(trajectories(member, p)) == DIGESTS[(member, p)]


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
