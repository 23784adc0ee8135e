import numpy as np

from elsa_hitl.sim.ratings import (
    FeltGait,
    Preference,
    RatingScale,
    comfort_loss,
    noise_free_scores,
    rate,
)

PREF = Preference()


def felt(drop=-3.0, onset=30.0, energy=0.15, n=1):
    return FeltGait(np.full(n, drop), np.full(n, onset), np.full(n, energy))


def test_comfort_is_best_at_the_preferred_configuration():
    d = np.linspace(0, 0.5, 51)
    p = np.column_stack([d, np.full(51, 7.0), np.full(51, 35.0)])
    loss = comfort_loss(p, felt(n=51), PREF)
    assert d[np.argmin(loss)] == PREF.d_pref
    assert loss.min() == 0.0
    onset = np.linspace(15, 45, 61)
    loss_t = comfort_loss(
        np.tile([PREF.d_pref, 7.0, 35.0], (61, 1)),
        FeltGait(np.full(61, -3.0), onset, np.full(61, 0.1)),
        PREF,
    )
    assert onset[np.argmin(loss_t)] == PREF.onset_pref_pct


def test_assistance_grows_with_energy_until_pushy_comfort_drops():
    e = np.linspace(0.0, 0.35, 36)
    p = np.tile([PREF.d_pref, 7.0, 35.0], (36, 1))
    f = FeltGait(np.full(36, -3.0), np.full(36, PREF.onset_pref_pct), e)
    comfort, assist = noise_free_scores(p, f, PREF, RatingScale())
    assert np.all(np.diff(assist) > 0)
    above = e[1:-1] > PREF.assist_mid_j_per_kg
    assert np.all(np.diff(np.diff(assist))[above] < 0)  # diminishing returns above the midpoint
    pushy = e > PREF.pushy_j_per_kg
    assert np.all(np.diff(comfort[pushy]) < 0) and np.ptp(comfort[~pushy]) == 0


def test_ratings_are_integers_on_the_scale_with_the_stated_noise():
    n = 4000
    p = np.tile([PREF.d_pref, 7.0, 35.0], (n, 1))
    scale = RatingScale(carry_over=0.0)
    c, _ = rate(p, felt(n=n), PREF, scale, np.random.default_rng(0))
    assert c.dtype.kind == "i" and c.min() >= 0 and c.max() <= 10
    latent_c, _ = noise_free_scores(p, felt(n=n), PREF, scale)
    # rounding adds about 1/sqrt(12) points of sd to the rating noise
    expected = np.sqrt(scale.noise_sd**2 + 1 / 12)
    assert abs(np.std(c - latent_c) - expected) < 0.05
    assert abs(np.mean(c - latent_c)) < 0.05


def test_carry_over_pulls_towards_previous_block():
    p = np.tile([PREF.d_pref, 7.0, 35.0], (2, 1))
    f = FeltGait(np.array([-12.0, -3.0]), np.array([30.0, 30.0]), np.array([0.1, 0.1]))
    no_noise = RatingScale(noise_sd=0.0, carry_over=0.5)
    c, _ = rate(p, f, PREF, no_noise, np.random.default_rng(0))
    latent, _ = noise_free_scores(p, f, PREF, no_noise)
    assert c[1] == np.clip(np.rint(0.5 * latent[1] + 0.5 * latent[0]), 0, 10)
