"""The truth oracle: known answers on a synthetic objective, and properties on VP01."""

import dataclasses

import numpy as np
import pytest

from elsa_hitl.device import TABLE_5_2
from elsa_hitl.sim import truth
from elsa_hitl.sim.recording import virtual_config

LO, HI = TABLE_5_2.lower, TABLE_5_2.upper


@pytest.fixture()
def synthetic(monkeypatch):
    """J(p) = -(1 - lambda_h) sum_i ((p_i - p0_i) / max_grid |p_i - p0_i|)^2 by construction:
    features f1..f3 = f_ref + (p - p0), f4..f6 = f_ref, constant ratings."""
    monkeypatch.setattr(truth, "_GRID_CACHE", {})
    monkeypatch.setattr(truth, "_TRUTH_CACHE", {})

    def install(p0):
        p0 = np.asarray(p0, float)

        def fake(cfgs, parameters):
            out = []
            for cfg, p in zip(cfgs, parameters, strict=True):
                p = np.atleast_2d(p)
                f = np.tile(truth.reference_features(cfg), (len(p), 1))
                f[:, :3] += p - p0
                out.append((f, np.full(len(p), 5.0), np.full(len(p), 5.0)))
            return out

        monkeypatch.setattr(truth, "_responses", fake)
        grid = truth.box_grid()
        scale = np.abs(grid - p0).max(axis=0)

        def j(p):
            return -0.5 * (((np.atleast_2d(p) - p0) / scale) ** 2).sum(axis=1)

        return j

    return install


def test_interior_optimum_known_answer(synthetic):
    p0 = np.array([0.23, 6.3, 41.0])
    j = synthetic(p0)
    cfg = dataclasses.replace(virtual_config(), participant_id="SYN")
    rc = truth.RewardConfig()
    p_star, j_star = truth.optimum(cfg, rc)
    np.testing.assert_allclose((p_star - p0) / (HI - LO), 0.0, atol=2e-3)
    assert j_star == pytest.approx(0.0, abs=1e-4)
    p_min, j_min = truth.worst(cfg, rc)
    far = np.where(p0 - LO > HI - p0, LO, HI)
    np.testing.assert_allclose(p_min, far)
    assert j_min == pytest.approx(-1.5)
    assert truth.regret(cfg, rc, [p_star])[0] == pytest.approx(0.0, abs=1e-4)
    assert truth.regret(cfg, rc, [p_min])[0] == pytest.approx(1.0)
    pts = LO + np.random.default_rng(0).random((50, 3)) * (HI - LO)
    np.testing.assert_allclose(
        truth.regret(cfg, rc, pts), (j_star - j(pts)) / (j_star - j_min), atol=1e-9
    )


def test_optimum_on_a_bound_known_answer(synthetic):
    synthetic([0.8, 2.0, 35.0])  # wants more damping and an earlier trigger than the box allows
    cfg = dataclasses.replace(virtual_config(), participant_id="SYN2")
    p_star, _ = truth.optimum(cfg, truth.RewardConfig())
    np.testing.assert_allclose(p_star[:2], [0.5, 3.0])
    assert p_star[2] == pytest.approx(35.0, abs=0.1)


@pytest.fixture(scope="module")
def vp01():
    cfg = virtual_config()
    rc = truth.RewardConfig()
    truth.solve([cfg], rc)
    return cfg, rc


def test_vp01_optimum_where_the_issue_found_it(vp01):
    cfg, rc = vp01
    p_star, j_star = truth.optimum(cfg, rc)
    assert 0.15 <= p_star[0] <= 0.26 and p_star[1] == pytest.approx(11.0) and p_star[2] >= 45
    grid = truth.box_grid((5, 5, 5))
    j = truth.objective(cfg, rc, grid)
    assert j_star >= j.max() - 1e-12
    r = truth.regret(cfg, rc, grid)
    assert r.min() >= 0.0 and r.max() <= 1.0
    p_min, _ = truth.worst(cfg, rc)
    assert truth.regret(cfg, rc, [p_star])[0] == pytest.approx(0.0, abs=1e-12)
    assert truth.regret(cfg, rc, [p_min])[0] == pytest.approx(1.0)


def test_objective_is_the_reward_formula(vp01):
    cfg, _ = vp01
    p = np.array([[0.1, 5.0, 30.0], [0.4, 9.0, 55.0]])
    f, c, a = truth.noise_free_response(cfg, p)
    s = f - truth.reference_features(cfg)
    sc = truth.truth_scales(cfg)
    for lam, alpha in ((0.0, 0.5), (1.0, 0.2), (0.3, 0.7)):
        rc = truth.RewardConfig(lambda_h=lam, alpha=alpha, weights=(1, 2, 0, 1, 0.5, 1))
        st = s / np.array(sc.state_scale)
        manual = (1 - lam) * -(st**2 @ np.array(rc.weights)) + lam * (
            alpha * (c - sc.comfort_mean) / sc.comfort_sd
            + (1 - alpha) * (a - sc.assistance_mean) / sc.assistance_sd
        )
        np.testing.assert_allclose(truth.objective(cfg, rc, p), manual)
    # the scales make |s~| <= 1 on the grid and the ratings standard over the box
    grid_s, grid_c, _ = truth._grid_response(cfg)
    assert np.abs(grid_s / np.array(sc.state_scale)).max() == pytest.approx(1.0)
    assert ((grid_c - sc.comfort_mean) / sc.comfort_sd).std() == pytest.approx(1.0)


def test_rejects_parameters_outside_the_box():
    with pytest.raises(ValueError, match=r"Table 5\.2"):
        truth.objective(virtual_config(), truth.RewardConfig(), [[0.2, 12.0, 30.0]])
    with pytest.raises(ValueError, match="lambda_h"):
        truth.RewardConfig(lambda_h=1.5)


def test_default_cohort_optima_spread():
    """Over the default cohort the optima fall in different places, inside and on bounds."""
    from elsa_hitl.sim.cohort import make_cohort

    members = make_cohort(15)
    rc = truth.RewardConfig()
    truth.solve(members, rc)
    rows = [truth.truth_summary(m, rc) for m in members]
    assert any(r["interior"] for r in rows) and any(not r["interior"] for r in rows)
    assert all(r["J_range"] > 1.0 for r in rows)
    d = [r["d_plant_star"] for r in rows]
    tau = [r["tau_lim_star"] for r in rows]
    assert max(d) - min(d) > 0.25 and max(tau) - min(tau) > 20.0
    assert len({r["on_bounds"] for r in rows}) >= 3


def test_batched_scoring_equals_per_participant(vp01):
    from elsa_hitl.sim.cohort import make_cohort

    cfg, rc = vp01
    other = make_cohort(3)[2]
    p = np.array([[0.1, 5.0, 30.0], [0.4, 9.0, 55.0], [0.25, 7.0, 35.0]])
    who = [cfg, other, cfg]
    np.testing.assert_allclose(
        truth.objective_many(who, rc, p),
        [truth.objective(w, rc, p[i : i + 1])[0] for i, w in enumerate(who)],
        rtol=0,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        truth.regret_many(who, rc, p),
        [truth.regret(w, rc, p[i : i + 1])[0] for i, w in enumerate(who)],
        atol=1e-12,
    )
