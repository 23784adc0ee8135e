"""Cross-validation grouped by real transition (design decision 6)."""

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.validate import ValidationSettings, cross_validate, fold_assignment
from tests.learn.synthetic import random_set


def test_folds_group_by_real_transition():
    rng = np.random.default_rng(5)
    data = random_set(rng, n_blocks=12)
    folds = fold_assignment(len(data.pairs), 4, seed=1)
    assert sorted(np.bincount(folds).tolist()) == [2, 3, 3, 3]
    cv = cross_validate(data, OPIConfig(n_iterations=4), ValidationSettings(cv_folds=4, seed=1))
    seen = []
    for f in cv:
        assert not set(f["train_transitions"]) & set(f["val_transitions"])
        assert sorted(f["train_transitions"] + f["val_transitions"]) == list(range(len(data.pairs)))
        seen += f["val_transitions"]
        assert f["overfit_ratio"] == pytest.approx(f["val_rmse"] / f["train_rmse"])
    assert sorted(seen) == list(range(len(data.pairs)))  # each transition validated exactly once


@pytest.mark.parametrize("k", [1, 6])
def test_fold_count_outside_two_to_n_is_rejected(k):
    with pytest.raises(ValueError, match=rf"validate\.cv_folds must be in \[2, 5\], got {k}"):
        fold_assignment(5, k, seed=0)
