"""The virtual cohort, and the one-block simulator against the session."""

import dataclasses
import hashlib

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.sim.cohort import ARCHETYPES, Population, cohort_table, make_cohort
from elsa_hitl.sim.participant import simulate_block, simulate_blocks, simulate_session
from elsa_hitl.sim.protocol import random_schedule
from elsa_hitl.sim.recording import virtual_config

# sha256 of a small default session (telemetry, blocks, truth) before the block API existed;
# the full 53 x 60 default session was checked the same way (16044baa...) when it was added
SMALL_DEFAULT_DIGEST = "0526aa9c707a4b58da56a1f0408638a647405182171903fdf364a4d192cccb66"


def _digest(s):
    h = hashlib.sha256()
    for t in s.telemetry:
        h.update(pd.util.hash_pandas_object(t, index=False).values.tobytes())
    for t in (s.blocks, s.truth_blocks, s.truth_cycles):
        h.update(pd.util.hash_pandas_object(t, index=False).values.tobytes())
        h.update(t.to_csv().encode())
    return h.hexdigest()


def test_default_session_unchanged():
    cfg = virtual_config(n_blocks=6, cycles_per_block=20, rated_cycles=5)
    assert _digest(simulate_session(cfg, progress=False)) == SMALL_DEFAULT_DIGEST


def test_cohort_deterministic_and_vp01_is_the_default():
    a, b = make_cohort(6, seed=3), make_cohort(6, seed=3)
    assert a == b
    assert a[0].config == virtual_config() and a[0].id == "VP01" and a[0].archetypes == ()
    assert make_cohort(6, seed=4)[1] != a[1]
    # member i does not depend on the cohort size
    assert make_cohort(9, seed=3)[:6] == a
    assert len({m.id for m in make_cohort(20)}) == 20


def test_members_within_population():
    pop = Population()
    members = make_cohort(20)
    table = cohort_table(members)
    assert table["mass_kg"].between(*pop.mass_kg).all()
    assert table["speed_kmh"].between(*pop.speed_kmh).all()
    assert table["l_heel_m"].between(*pop.heel_lever_m).all()
    assert table["d_pref"].iloc[1:].between(*pop.d_pref).all()
    assert table["stride_s"].between(1.4, 2.4).all()
    labels = {a for m in members for a in m.archetypes}
    assert labels == set(ARCHETYPES)  # every kind of hard participant is in the default cohort
    assert {m.level for m in members} == {"transtibial", "transfemoral"}
    noisy = [m.config.scale.noise_sd for m in members if "noisy" in m.archetypes]
    assert min(noisy) >= pop.noisy_sd[0]


def test_blocks_reproduce_the_session_telemetry():
    """Walking a session's blocks with its generator gives its telemetry, block by block."""
    cfg = virtual_config(n_blocks=3, cycles_per_block=12, rated_cycles=4)
    session = simulate_session(cfg, progress=False)
    rng = np.random.default_rng(cfg.seed)
    schedule = random_schedule(cfg.protocol, rng)
    for k in range(3):
        blk = simulate_block(cfg, schedule[k], rng, block=k, n_blocks=3)
        pd.testing.assert_frame_equal(blk.telemetry, session.telemetry[k])
        truth = session.truth_cycles[session.truth_cycles["block"] == k].reset_index(drop=True)
        pd.testing.assert_frame_equal(blk.truth_cycles, truth)


def test_batch_equals_single_across_participants():
    members = make_cohort(4)
    cfgs = [
        dataclasses.replace(
            m.config,
            protocol=dataclasses.replace(m.config.protocol, cycles_per_block=10, rated_cycles=3),
        )
        for m in members
    ]
    ps = np.array([[0.1, 4.0, 20.0], [0.3, 9.0, 50.0], [0.5, 11.0, 60.0], [0.0, 3.0, 10.0]])
    batch = simulate_blocks(
        cfgs,
        ps,
        [np.random.default_rng(s) for s in range(4)],
        previous=ps[::-1],
        block=2,
        n_blocks=10,
    )
    for i in (1, 3):
        one = simulate_block(
            cfgs[i], ps[i], np.random.default_rng(i), previous=ps[::-1][i], block=2, n_blocks=10
        )
        pd.testing.assert_frame_equal(batch[i].telemetry, one.telemetry)
        assert (batch[i].comfort, batch[i].assistance) == (one.comfort, one.assistance)
        assert batch[i].latent == one.latent


def test_block_rejects_parameters_outside_the_box():
    with pytest.raises(ValueError, match=r"Table 5\.2"):
        simulate_block(virtual_config(), [0.6, 7.0, 35.0], np.random.default_rng(0))
