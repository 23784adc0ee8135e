"""The trained model: save / load, Q, and the Appendix E identity."""

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import (
    OPIModel,
    appendix_e_identity,
    cost_model,
    matrix_to_theta,
    theta_to_matrix,
    train,
)
from tests.learn.synthetic import random_set


def test_trained_model_saves_and_loads_to_the_same_policy(tmp_path):
    rng = np.random.default_rng(4)
    data = random_set(rng, n_blocks=8)
    model = train(data, OPIConfig(n_iterations=6))
    model.save(tmp_path / "m")
    again = OPIModel.load(tmp_path / "m")
    s = rng.normal(size=(30, 6)) * 5
    p = np.tile([0.2, 7.0, 30.0], (30, 1))
    assert np.array_equal(model.policy(s, p), again.policy(s, p))
    assert again.history.delta == model.history.delta and again.config == model.config
    assert np.array_equal(matrix_to_theta(again.S), matrix_to_theta(model.S))
    assert np.array_equal(theta_to_matrix(matrix_to_theta(model.S), 10), model.S)
    assert (tmp_path / "m" / "model.json").read_text() == (
        model.save(tmp_path / "n") or (tmp_path / "n" / "model.json").read_text()
    )


def test_q_takes_physical_units():
    data = random_set(np.random.default_rng(16), n_blocks=8)
    model = train(data, OPIConfig(n_iterations=3))
    s, a = data.states[0][:2], data.actions[:1].repeat(2, axis=0)
    norm = model.normalisers
    mu = np.hstack([np.ones((2, 1)), norm.states(s), norm.actions(a)])
    assert np.allclose(model.q(s, a), np.einsum("ni,ij,nj->n", mu, model.S, mu), rtol=1e-13)


def test_appendix_e_identity_is_consistent():
    data = random_set(np.random.default_rng(17), n_blocks=8)
    model = train(data, OPIConfig(n_iterations=5))
    e = appendix_e_identity(model, data)
    costs = cost_model(data, model.normalisers, model.config)
    all_u = np.concatenate(
        [costs.pair_costs(t, k, j).ravel() for t, (k, j) in enumerate(data.pairs)]
    )
    assert e["mean_cost"] == pytest.approx(all_u.mean(), rel=1e-12)
    assert e["horizon_value"] == pytest.approx(all_u.mean() / 0.1, rel=1e-12)
    assert e["S11"] == model.S[0, 0]
    assert e["predicted_S11"] == pytest.approx(e["horizon_value"] - e["mean_quadratic_terms"])


def test_a_fit_does_not_depend_on_what_the_process_trained_before():
    """The evaluation SDP is cached and warm-started within one training run only: the same
    data give the same S whether or not another fit ran first in this process."""
    from tests.learn.synthetic import random_set

    data = random_set(np.random.default_rng(21), n_blocks=8)
    other = random_set(np.random.default_rng(22), n_blocks=8)
    cfg = OPIConfig(n_iterations=6)
    first = train(data, cfg).S
    train(other, cfg.replace(gamma=0.8))
    np.testing.assert_array_equal(train(data, cfg).S, first)


def test_training_runs_blas_on_one_thread_and_restores_the_callers_limits():
    """train pins BLAS to one thread (the loop's matrices are small) and gives back the
    caller's setting; the fit equals the loop's run under a two-thread BLAS."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from elsa_hitl.learn.opi import fit_normalisers
    from elsa_hitl.learn.opi.evaluation import fresh_evaluation_problems
    from elsa_hitl.learn.opi.loop import policy_iteration

    seen: list[int] = []
    data = random_set(np.random.default_rng(23), n_blocks=8)
    cfg = OPIConfig(n_iterations=6)

    import elsa_hitl.learn.opi.model as model_module

    real = model_module.policy_iteration

    def spy(*args):
        seen.extend(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")
        return real(*args)

    model_module.policy_iteration = spy
    try:
        with threadpool_limits(limits=2, user_api="blas"):  # the caller's setting
            before = [i["num_threads"] for i in threadpool_info()]
            fit = train(data, cfg)
            after = [i["num_threads"] for i in threadpool_info()]
    finally:
        model_module.policy_iteration = real
    assert seen and set(seen) == {1}
    assert after == before
    norm = fit_normalisers(data, cfg)
    fresh_evaluation_problems()  # as train does: no warm start from the fit above
    with threadpool_limits(limits=2, user_api="blas"):
        threaded = policy_iteration(data, norm, cost_model(data, norm, cfg), cfg)
    np.testing.assert_allclose(threaded.S[threaded.best], fit.S, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize(
    ("state", "params", "message"),
    [
        ([np.nan, 0, 0, 0, 0, 0], [0.2, 7.0, 30.0], "expected 6 finite numbers"),
        ([0.0] * 5, [0.2, 7.0, 30.0], "expected 6 finite numbers"),
        ([0.0] * 6, [0.2, 7.0], "expected 3 finite numbers"),
        ([0.0] * 6, [0.2, np.inf, 30.0], "expected 3 finite numbers"),
        ([0.0] * 6, [0.7, 7.0, 61.0], "d_plant = 0.7 outside .0, 0.5.; tau_lim = 61 outside"),
    ],
)
def test_recommend_refuses_a_bad_state_or_inadmissible_parameters(state, params, message):
    """Never NaN out of NaN in, never a broadcast error: a clear message instead."""
    model = train(random_set(np.random.default_rng(4), n_blocks=8), OPIConfig(n_iterations=3))
    with pytest.raises(ValueError, match=message):
        model.recommend(np.array(state, float), np.array(params, float))
    a = model.recommend(np.zeros(6), np.array([0.5, 11.0, 60.0]))  # on the upper bounds
    assert np.all(np.isfinite(a)) and np.all(a <= 0)


def test_the_first_training_of_a_process_runs_every_blas_on_one_thread():
    """In a fresh interpreter the solver stack is imported inside train: its BLAS libraries
    (SciPy's, SCS's) must be limited from the first training on, not from the second."""
    import os
    import subprocess
    import sys

    code = """
import numpy as np
from threadpoolctl import threadpool_info
import elsa_hitl.learn.opi.model as M
from elsa_hitl.learn.config import OPIConfig
from tests.learn.synthetic import random_set
seen = []
real = M.policy_iteration
def spy(*args):
    seen.append(sorted(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"))
    return real(*args)
M.policy_iteration = spy
M.train(random_set(np.random.default_rng(1), n_blocks=6), OPIConfig(n_iterations=3))
libs = [i for i in threadpool_info() if i["user_api"] == "blas"]
print(len(libs), seen[0])
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2"},
    )  # fmt: skip
    n_libs, during = out.stdout.strip().split(" ", 1)
    assert int(n_libs) >= 2  # NumPy's and SciPy's at least
    assert during == str([1] * int(n_libs))
