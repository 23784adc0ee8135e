"""OPIConfig (Table 6.2) and its construction from the `train` section of params.yaml."""

import dataclasses

import numpy as np
import pytest
import yaml

from elsa_hitl.learn.config import OPIConfig, config_from_params
from tests.conftest import ROOT


def train_section():
    """The OPI settings of params.yaml's `train` section (not the stage's own extras)."""
    section = yaml.safe_load((ROOT / "params.yaml").read_text())["train"]
    section.pop("small_dataset_transitions")
    return section


def test_params_yaml_mirrors_the_dataclass_defaults():
    assert config_from_params(**train_section()) == OPIConfig()


def test_every_argument_is_required_and_keyword_only():
    args = train_section()
    args.pop("gamma")
    with pytest.raises(TypeError, match="gamma"):
        config_from_params(**args)
    with pytest.raises(TypeError):
        config_from_params(*train_section().values())


def test_config_from_params_reads_command_line_booleans():
    base = train_section()
    assert config_from_params(**{**base, "use_bias": "true"}).use_bias is True
    assert config_from_params(**{**base, "use_bias": "false"}).use_bias is False
    assert config_from_params(**{**base, "use_bias": False}).use_bias is False
    got = config_from_params(**{**base, "R_a_per_dim_scale": "1,1,5"})
    assert got.R_a_per_dim_scale == (1.0, 1.0, 5.0)
    weights = config_from_params(**{**base, "feature_weights": "1,2,3,4,5,6"}).feature_weights
    assert weights == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    with pytest.raises(ValueError, match="needs 6 values"):
        config_from_params(**{**base, "feature_weights": "1,2"})


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("feature_weights", "1,2", r"train\.feature_weights needs 6 values.*'1,2'"),
        ("R_a_per_dim_scale", "1,5", r"train\.R_a_per_dim_scale needs 3 values.*'1,5'"),
        ("R_a_per_dim_scale", "1,1,1,1", r"train\.R_a_per_dim_scale needs 3 values"),
        ("reward_on", "later", r"train\.reward_on must be 'next' or 'current', got 'later'"),
        ("state_scaling", "zscore", r"train\.state_scaling must be 'max_abs' or 'minmax'"),
    ],
)
def test_wrong_values_are_rejected_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        config_from_params(**{**train_section(), field: value})


def test_action_cost_applies_the_per_dimension_scale():
    # R = diag(sqrt s) R_a diag(sqrt s): with R_a = I, diag(s); an off-diagonal R_a entry r
    # between dims 0 and 2 becomes r sqrt(s_0 s_2) = 0.5 * sqrt(4 * 9) = 3
    cfg = OPIConfig(R_a_per_dim_scale=(4.0, 1.0, 9.0))
    assert np.allclose(cfg.action_cost, np.diag([4.0, 1.0, 9.0]))
    coupled = cfg.replace(R_a=((1.0, 0.0, 0.5), (0.0, 1.0, 0.0), (0.5, 0.0, 1.0)))
    assert coupled.action_cost[0, 2] == pytest.approx(3.0)


def test_n_mu_and_dict_round_trip():
    assert OPIConfig().n_mu == 10 and OPIConfig(use_bias=False).n_mu == 9
    cfg = OPIConfig(gamma=0.8, solvers=("SCS",), feature_weights=(2.0,) * 6)
    again = OPIConfig.from_dict(cfg.to_dict())
    assert again == cfg
    assert dataclasses.asdict(again) == dataclasses.asdict(cfg)
