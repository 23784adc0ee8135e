"""Each default lives in one place: a settings dataclass, which params.yaml mirrors."""

import dataclasses

import yaml

from elsa_hitl.gait.events import EventSettings
from elsa_hitl.gait.extract import ReliabilitySettings
from elsa_hitl.learn.validate import ValidationSettings
from elsa_hitl.sim.recording import virtual_config
from tests.conftest import ROOT

PARAMS = yaml.safe_load((ROOT / "params.yaml").read_text())


def test_acquire_section_mirrors_the_virtual_participant_defaults():
    cfg = virtual_config()
    section = PARAMS["acquire"]
    assert section["source"] == "virtual"
    mirrored = {
        "participant_id": cfg.participant_id,
        "seed": cfg.seed,
        "n_blocks": cfg.protocol.n_blocks,
        "cycles_per_block": cfg.protocol.cycles_per_block,
        "rated_cycles": cfg.protocol.rated_cycles,
        "mass_kg": cfg.gait.mass_kg,
        "speed_kmh": cfg.gait.speed_kmh,
        "side": cfg.side,
        "sample_rate_hz": cfg.sensor.sample_rate_hz,
    }
    assert {k: section[k] for k in mirrored} == mirrored
    assert section["corruption_scale"] == 1.0


def test_extract_features_section_mirrors_the_settings_dataclasses():
    fields = {f.name: f.default for f in dataclasses.fields(EventSettings)}
    fields |= {f.name: f.default for f in dataclasses.fields(ReliabilitySettings)}
    section = PARAMS["extract_features"]
    assert set(section) <= set(fields), set(section) - set(fields)
    assert {k: fields[k] for k in section} == section


def test_validate_section_mirrors_the_validation_settings():
    defaults = {f.name: f.default for f in dataclasses.fields(ValidationSettings)}
    assert PARAMS["validate"] == defaults


def test_virtual_config_overrides_only_what_it_is_given():
    base, other = virtual_config(), virtual_config(n_blocks=4, seed=3)
    assert other.protocol.n_blocks == 4 and other.seed == 3
    assert other.protocol.cycles_per_block == base.protocol.cycles_per_block
    assert dataclasses.replace(other, seed=base.seed, protocol=base.protocol) == base


def test_closed_loop_section_mirrors_the_study_settings():
    from elsa_hitl.evaluation.study import ClosedLoopSettings, settings_from_params

    assert settings_from_params(**PARAMS["closed_loop"]) == ClosedLoopSettings()


def test_default_opi_section_mirrors_the_default_configuration():
    from elsa_hitl.evaluation.strategies import StrategySettings
    from elsa_hitl.learn.config import DEFAULT_OPI, THESIS_OPI, OPIConfig, config_from_params

    assert config_from_params(**PARAMS["default_opi"]) == DEFAULT_OPI
    assert THESIS_OPI == OPIConfig()  # the thesis-faithful configuration keeps its name
    assert StrategySettings().default_opi.config == DEFAULT_OPI
    # the default differs from the thesis in exactly the documented fields
    diff = {
        f.name
        for f in dataclasses.fields(OPIConfig)
        if getattr(DEFAULT_OPI, f.name) != getattr(THESIS_OPI, f.name)
    }
    assert diff == {"state", "R_a_per_dim_scale", "step_limit"}


def test_clinic_section_mirrors_the_advice_settings():
    """The command's defaults (used outside a project) equal the project's params."""
    from elsa_hitl.clinic import AdviceSettings

    c = PARAMS["clinic"]
    assert AdviceSettings() == AdviceSettings(
        level=c["level"],
        support_distance=c["support_distance"],
        min_valid_cycles=PARAMS["build_transitions"]["min_cycles_per_block"],
    )
