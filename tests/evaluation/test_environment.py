"""The block environment against the pipeline (acquire + extract_features), known answers."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.evaluation.environment import (
    contract_channels,
    contract_frame,
    measure,
    participant_reference_values,
    raw_block,
    walk,
    walk_many,
)
from elsa_hitl.gait.extract import BlockChannels, ExtractSettings, extract_participant
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.rawdata import read_raw, write_raw
from elsa_hitl.sim.participant import simulate_block
from elsa_hitl.sim.protocol import random_schedule
from elsa_hitl.sim.recording import acquire_virtual, virtual_config
from elsa_hitl.sim.truth import RewardConfig, noise_free_response, reference_features

N_BLOCKS, CYCLES = 3, 16


@pytest.fixture(scope="module")
def small_cfg():
    return virtual_config(n_blocks=N_BLOCKS, cycles_per_block=CYCLES, rated_cycles=5)


@pytest.fixture(scope="module")
def acquired(tmp_path_factory, small_cfg):
    raw, _ = acquire_virtual(small_cfg, tmp_path_factory.mktemp("raw"), progress=False)
    return raw, extract_participant(raw, ExtractSettings(), progress=False)


def _session_walks(cfg):
    rng = np.random.default_rng(cfg.seed)
    schedule = random_schedule(cfg.protocol, rng)
    return [walk(cfg, schedule[k], rng, block=k, n_blocks=N_BLOCKS) for k in range(N_BLOCKS)]


def test_features_equal_acquire_plus_extract(small_cfg, acquired):
    """Known answer: walking the session's blocks with its generator gives its cycles."""
    _, cycles = acquired
    walked = _session_walks(small_cfg)
    mine = pd.concat([w.cycles for w in walked], ignore_index=True)
    pd.testing.assert_frame_equal(mine, cycles.reset_index(drop=True))
    ref = participant_reference_values(small_cfg)
    for k, w in enumerate(walked):
        valid = cycles[(cycles["block"] == k) & cycles["valid"]]
        np.testing.assert_array_equal(w.states, valid[list(FEATURES)].to_numpy() - ref)


def test_in_memory_frames_equal_read_raw(tmp_path, small_cfg):
    sim = simulate_block(small_cfg, [0.3, 6.0, 45.0], np.random.default_rng(3))
    blocks = pd.DataFrame(
        {
            "block": [0],
            "d_plant": [0.3],
            "theta_trig": [6.0],
            "tau_lim": [45.0],
            "comfort": [sim.comfort],
            "assistance": [sim.assistance],
        }
    )
    info = {"id": "VP01", "mass_kg": 75.0, "side": "right", "speed_kmh": 1.0, "notes": ""}
    write_raw(tmp_path / "VP01", info, blocks, [sim.telemetry])
    pd.testing.assert_frame_equal(
        contract_frame(sim.telemetry), read_raw(tmp_path / "VP01").telemetry[0]
    )


def test_channels_equal_the_tables_the_pipeline_reads():
    """The array path of `measure` equals the table path bit for bit: the channels of the
    block's columns are those of the contract frame (NaN and the sign of zero included), and
    the cycles are `extract_participant` of `raw_block`, on blocks with every corruption."""
    cfg = virtual_config(n_blocks=6, cycles_per_block=30, rated_cycles=5, corruption_scale=4.0)
    ps = np.array([[0.0, 3.0, 20.0], [0.5, 11.0, 50.0], [0.25, 7.0, 35.0]])
    sims = [simulate_block(cfg, p, np.random.default_rng(k), block=k) for k, p in enumerate(ps)]
    kinds = set().union(*(set(s.truth_cycles["corruption"]) for s in sims))
    assert {"dropout", "double_hs", "missed_hs"} <= kinds
    for k, sim in enumerate(sims):
        mine = contract_channels(sim.telemetry_columns)
        theirs = BlockChannels.of(contract_frame(sim.telemetry))
        for name in ("t", "fsm", "angle", "torque", "velocity"):
            a, b = getattr(mine, name), getattr(theirs, name)
            assert a.dtype == b.dtype == np.float64
            np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(np.signbit(a), np.signbit(b))
        assert np.isnan(mine.angle).any() and np.isnan(mine.fsm).any()
        walked = measure(cfg, sim, block=k)
        table = extract_participant(raw_block(cfg, sim, block=k), ExtractSettings(), False)
        pd.testing.assert_frame_equal(walked.cycles, table)
        valid = table.loc[table["valid"], list(FEATURES)].to_numpy()
        np.testing.assert_array_equal(walked.states, valid - participant_reference_values(cfg))


def test_walk_many_equals_walk_and_is_deterministic(small_cfg):
    other = dataclasses.replace(small_cfg, body=dataclasses.replace(small_cfg.body, l_heel=0.07))
    ps = np.array([[0.1, 4.0, 20.0], [0.4, 10.0, 55.0]])
    many = walk_many(
        [small_cfg, other],
        ps,
        [np.random.default_rng(s) for s in (1, 2)],
        previous=[[0.2, 7.0, 30.0], [np.nan] * 3],
    )
    one = walk(other, ps[1], np.random.default_rng(2))
    pd.testing.assert_frame_equal(many[1].cycles, one.cycles)
    assert (many[1].comfort, many[1].assistance) == (one.comfort, one.assistance)
    again = walk(small_cfg, ps[0], np.random.default_rng(1), previous=[0.2, 7.0, 30.0])
    pd.testing.assert_frame_equal(many[0].cycles, again.cycles)
    for w in many:
        assert 0 <= w.comfort <= 10 and 0 <= w.assistance <= 10
        assert w.states.shape == (w.n_valid, 6) and w.n_valid > 0.7 * CYCLES
        assert np.isfinite(w.measured_reward(RewardConfig()))


def test_references_match_gait(small_cfg):
    np.testing.assert_allclose(
        reference_features(small_cfg), participant_reference_values(small_cfg)
    )


def test_noise_free_features_match_extracted_on_a_clean_block():
    """Truth features vs the pipeline's on a noise-free, corruption-free block at fixed p."""
    cfg = virtual_config(cycles_per_block=12, rated_cycles=4, corruption_scale=0.0)
    zero = dataclasses.replace
    cfg = zero(
        cfg,
        variability=zero(
            cfg.variability,
            stride_cv=0.0,
            stance_frac_sd=0.0,
            progression_cv=0.0,
            load_cv=0.0,
            theta_hs_sd_deg=0.0,
            contact_sd_deg=0.0,
        ),
        drift=zero(
            cfg.drift,
            fatigue_stride=0.0,
            fatigue_load=0.0,
            adaptation_stride=0.0,
            adaptation_progression=0.0,
        ),
        sensor=zero(cfg.sensor, angle_noise_deg=0.0, torque_noise_nm=0.0, velocity_noise_dps=0.0),
    )
    for p in ([0.25, 7.0, 35.0], [0.05, 4.0, 15.0], [0.45, 10.5, 58.0]):
        w = walk(cfg, p, np.random.default_rng(0))
        measured = w.cycles.loc[w.cycles["valid"], list(FEATURES)].median().to_numpy()
        truth, _, _ = noise_free_response(cfg, [p])
        # f1 deg, f2 s, f3 deg/s, f4 s, f5 N m, f6 J: within filtering and 500 Hz sampling
        tol = np.array([0.6, 0.02, 6.0, 0.05, 1.5, 0.6])
        assert np.all(np.abs(measured - truth[0]) <= tol), (p, measured, truth[0])


def test_reference_values_and_scales_are_cached_per_configuration(small_cfg):
    """The per-participant caches of `measure` return what the uncached calls return, for
    each configuration its own (never a stale value of another), and a fresh array each call."""
    from elsa_hitl.evaluation import environment
    from elsa_hitl.gait.references import bundled_references, participant_references
    from elsa_hitl.sim.truth import truth_scales

    heavier = dataclasses.replace(
        small_cfg,
        gait=dataclasses.replace(
            small_cfg.gait,
            mass_kg=small_cfg.gait.mass_kg + 10.0,
            stride_s_at_ref=small_cfg.gait.stride_s_at_ref * 1.1,
        ),
    )
    for cfg in (small_cfg, heavier, small_cfg, heavier):
        g = cfg.gait
        table = participant_references(bundled_references(), g.stride_s, g.mass_kg, g.speed_kmh)
        expected = np.asarray(table.set_index("feature").loc[list(FEATURES), "value"], dtype=float)
        got = participant_reference_values(cfg)
        np.testing.assert_array_equal(got, expected)
        got[:] = 0.0  # the caller's copy: the cache keeps its own
        np.testing.assert_array_equal(participant_reference_values(cfg), expected)
        assert environment._scales(cfg) == truth_scales(cfg)
    assert not np.array_equal(
        participant_reference_values(small_cfg), participant_reference_values(heavier)
    )
    assert environment._scales(small_cfg) != environment._scales(heavier)
