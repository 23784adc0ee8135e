"""Shared fixtures: small simulated sessions and the path to ../shared/data."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from elsa_hitl.sim.participant import SimulatedSession, simulate_session
from elsa_hitl.sim.recording import virtual_config

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def shared_path(*parts: str) -> Path:
    """A file under ../shared/data, or skip the test when it is absent (a user's machine)."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not present (development data only)")
    return path


@pytest.fixture(scope="session")
def small_session() -> SimulatedSession:
    """14 blocks x 30 cycles of the default participant (about 2 s to simulate)."""
    cfg = virtual_config(n_blocks=14, cycles_per_block=30, rated_cycles=10)
    return simulate_session(cfg, progress=False)


@pytest.fixture(scope="session")
def default_session() -> SimulatedSession:
    """The full default participant (53 x 60), simulated once per test run."""
    return simulate_session(virtual_config(), progress=False)


@pytest.fixture()
def clean_config():
    """The default configuration without corrupted cycles, few blocks."""
    return dataclasses.replace(
        virtual_config(n_blocks=4, cycles_per_block=12, rated_cycles=5, corruption_scale=0.0)
    )


@pytest.fixture(scope="session")
def default_extracted(tmp_path_factory, default_session):
    """The default participant written, read back and through extract_features:
    (raw session, cycles, blocks)."""
    from elsa_hitl.gait.extract import ExtractSettings, block_summary, extract_participant
    from elsa_hitl.rawdata import read_raw, write_raw
    from elsa_hitl.sim.recording import write_truth

    folder = tmp_path_factory.mktemp("raw_default") / "VP01"
    write_raw(
        folder, default_session.participant, default_session.blocks, default_session.telemetry
    )
    write_truth(folder / "truth", default_session)
    raw = read_raw(folder)
    cycles = extract_participant(raw, ExtractSettings(), progress=False)
    return raw, cycles, block_summary(cycles, raw)


@pytest.fixture(scope="session")
def default_transitions(default_extracted):
    """The default participant through build_references and build_transitions."""
    from elsa_hitl.gait.references import bundled_references, participant_references
    from elsa_hitl.learn.transitions import build_transition_set, cycle_states

    raw, cycles, blocks = default_extracted
    stride = float(cycles.loc[cycles["valid"], "stride_s"].median())
    mass, speed = raw.participant.mass_kg, raw.participant.speed_kmh
    refs = participant_references(bundled_references(), stride, mass, speed).assign(
        participant=raw.participant.id
    )
    return build_transition_set(cycle_states(cycles, refs), blocks)


@pytest.fixture(scope="session")
def mini_project(tmp_path_factory):
    """A scratch project run through acquire ... clinic by the stage functions
    (tests/stages/mini.py): (root, {stage: result, "untouched": {stage: bool}})."""
    from tests.stages.mini import build

    root = tmp_path_factory.mktemp("project")
    return root, build(root)


def load_script(name: str):
    """Import scripts/<name>.py as a module (scripts/ is not a package)."""
    import importlib.util
    import sys

    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses resolve their module through sys.modules
    spec.loader.exec_module(module)
    return module
