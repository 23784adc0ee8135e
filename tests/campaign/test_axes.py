"""The axis registry (Table 7.1, Section 7.2): every axis parses, spells and displays its
tested values, changes exactly its own OPIConfig field, and registers the thesis's figures."""

import re

import numpy as np
import pytest

from elsa_hitl.campaign.axes import AXES, AXIS_NAMES, get_axis, thesis_grid
from elsa_hitl.figures.ablation import CAPTIONS, axis_figure_caption
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import fit_normalisers
from tests.learn.synthetic import random_set

AXIS_IDS = [a.name for a in AXES]


def figure_ids(material: str) -> set[str]:
    """Figure numbers named in a thesis reference: "Figures 8.7-8.9" -> 8.7, 8.8, 8.9."""
    out = set()
    for first, last in re.findall(r"Figures? ([0-9A-G]+\.\d+)(?:-([0-9A-G]+\.\d+))?", material):
        chapter, lo = first.split(".")
        hi = last.split(".")[1] if last else lo
        out |= {f"{chapter}.{i}" for i in range(int(lo), int(hi) + 1)}
    return out


def test_registry_is_table_7_1():
    assert AXIS_NAMES == (
        "feature_weights",
        "R_a_per_dim_scale",
        "gamma",
        "lambda_reg",
        "lambda_h",
        "alpha",
    )
    assert [len(v) for v in thesis_grid().values()] == [1, 3, 3, 7, 4, 4]  # 22 variants
    with pytest.raises(ValueError, match="unknown axis 'beta'"):
        get_axis("beta")


@pytest.mark.parametrize("axis", AXES, ids=AXIS_IDS)
def test_axis_parses_and_displays_its_table_7_1_values(axis):
    parsed = axis.parse_values(";".join(axis.thesis_values))
    assert len(parsed) == len(axis.thesis_values)
    # every tested value of Table 7.1 has its transcribed numbers, in the same spelling
    assert [axis.key(v) for v in parsed] == list(axis.reported)
    assert [axis.key(v) for v in axis.thesis_values] == list(axis.reported)
    assert all(axis.display(v) and " " not in axis.display(v) for v in parsed)
    # the baseline of Table 7.1 is OPIConfig's default
    assert axis.key(axis.of_config(OPIConfig())) == axis.key(axis.thesis_baseline)
    with pytest.raises(ValueError, match=f"ablations.{axis.name}: no values"):
        axis.parse_values(" ; ")


@pytest.mark.parametrize("axis", AXES, ids=AXIS_IDS)
def test_applying_a_value_changes_exactly_its_own_field(axis):
    data = random_set(np.random.default_rng(3))
    cfg = OPIConfig()
    norm = fit_normalisers(data, cfg)
    for value in axis.parse_values(list(axis.thesis_values)):
        new = axis.apply(cfg, value, data, norm)
        changed = [k for k, v in new.to_dict().items() if v != cfg.to_dict()[k]]
        # every value of Table 7.1 differs from the baseline, so its field (only) changes
        assert changed == [axis.name], (axis.name, value, changed)
        assert axis.key(axis.of_config(new)) in (axis.key(value), "custom")


@pytest.mark.parametrize("axis", AXES, ids=AXIS_IDS)
def test_every_thesis_figure_of_the_axis_is_registered(axis):
    registered = [s.figure for s in axis.figures]
    assert set(registered) == figure_ids(axis.thesis_material), axis.name
    assert len(registered) == len(set(registered))
    for spec in axis.figures:
        assert axis_figure_caption(spec) == (
            f"**Figure {spec.figure}.** {CAPTIONS[spec.caption_key or spec.figure]}"
        )
        assert spec.title.startswith(f"Figure {spec.figure} ")
    assert axis.figures_note


def test_registered_figures_are_the_ablation_figures_of_the_design():
    """design.md: 8.7-8.10, C.1, E.1, F.1, F.2, G.1, G.2 come from the ablation chapters."""
    ids = [s.figure for a in AXES for s in a.figures]
    assert sorted(ids) == sorted(
        ["8.7", "8.8", "8.9", "8.10", "C.1", "E.1", "F.1", "F.2", "G.1", "G.2"]
    )
    assert set(CAPTIONS) == set(ids)


def test_value_errors_name_the_axis_and_the_value():
    with pytest.raises(ValueError, match="needs three scales"):
        get_axis("R_a_per_dim_scale").parse("1,5")
    with pytest.raises(ValueError, match="unknown preset 'equal'"):
        get_axis("feature_weights").parse("equal")
    with pytest.raises(ValueError, match="needs the training data"):
        fw = get_axis("feature_weights")
        fw.apply(OPIConfig(), "inverse_variance", None, None)
    with pytest.raises(ValueError):
        get_axis("gamma").parse("high")


def test_parse_values_accepts_strings_lists_and_one_number():
    gamma = get_axis("gamma")
    assert gamma.parse_values("0.80;0.85; 0.95") == [0.8, 0.85, 0.95]
    assert gamma.parse_values([0.8, "0.85"]) == [0.8, 0.85]
    assert gamma.parse_values(0.95) == [0.95]  # papermill passes `-p gamma 0.95` as a float
    assert get_axis("R_a_per_dim_scale").parse_values("1, 1, 5;1,3,5") == ["1,1,5", "1,3,5"]


def test_params_yaml_grid_is_table_7_1():
    """The grid users edit (params.yaml `ablations`) is exactly Table 7.1."""
    import yaml

    from elsa_hitl.paths import project_root

    grid = yaml.safe_load((project_root() / "params.yaml").read_text())["ablations"]
    assert tuple(grid) == AXIS_NAMES
    for name, values in grid.items():
        axis = get_axis(name)
        parsed = [axis.key(v) for v in axis.parse_values(values)]
        assert parsed == [axis.key(v) for v in axis.thesis_values], name


@pytest.mark.parametrize(
    "axis, raw, key",
    [
        ("gamma", "0.80", "0.8"),
        ("gamma", 0.95, "0.95"),
        ("lambda_reg", "1e-2", "0.01"),
        ("lambda_reg", "1e-5", "1e-05"),
        ("lambda_reg", 10.0, "10"),
        ("lambda_h", "0", "0"),
        ("R_a_per_dim_scale", "1, 1, 5", "1,1,5"),
        ("feature_weights", "inverse_variance", "inverse_variance"),
    ],
)
def test_value_key_spellings(axis, raw, key):
    assert get_axis(axis).key(raw) == key
