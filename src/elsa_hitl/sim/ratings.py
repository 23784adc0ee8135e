"""Latent preference of the virtual participant and its 0-10 comfort / assistance ratings.

Comfort and perceived assistance (Section 7.1.2) come from a participant-specific utility over
the parameters and the gait the participant feels over the rated cycles:

* comfort prefers a heel response of a given firmness (``d_plant`` near ``d_pref``), dislikes
  foot slap (a plantarflexion drop deeper than ``slap_deg``), likes push-off that starts at a
  preferred point of stance, and turns down when assistance becomes pushy (push-off energy
  above a share of the healthy reference);
* perceived assistance grows with push-off energy along a logistic psychometric curve
  (saturating: diminishing returns at high energy), and drops when push-off starts late.

A score maps the loss or level onto the participant's own range of the scale, blended
with the previous block's score (carry-over, an anchoring effect of sequential ratings),
plus Gaussian rating noise, then rounded to an integer on the bounded 0-10 scale the
participant answers on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FeltGait:
    """What the participant feels in a block, averaged over its rated cycles; shape (n_blocks,)."""

    drop_deg: FloatArray
    """Plantarflexion drop after heel strike (negative) [deg]."""
    push_off_onset_pct: FloatArray
    """Entry into push-off, in percent of the gait cycle [%]."""
    push_off_energy_j_per_kg: FloatArray
    """Net push-off energy per body mass [J/kg]."""


@dataclass(frozen=True)
class Preference:
    """Latent, participant-specific preference (the ground truth the ratings come from)."""

    d_pref: float = 0.22
    """Preferred plantarflexion damping [N m/(deg/s)]."""
    d_width: float = 0.25
    """Damping distance at which comfort falls by w_damp [N m/(deg/s)]."""
    w_damp: float = 0.8
    """Comfort weight of the heel-firmness term [-]."""
    slap_deg: float = 5.0
    """Drop beyond which the heel response feels like foot slap [deg]."""
    w_slap: float = 0.5
    """Comfort loss per 5 deg of drop beyond slap_deg, squared [-]."""
    onset_pref_pct: float = 30.0
    """Push-off onset that feels well timed [% of cycle]."""
    onset_width_pct: float = 12.0
    """Onset distance at which comfort falls by w_timing [% of cycle]."""
    w_timing: float = 0.5
    """Comfort weight of push-off timing [-]."""
    pushy_j_per_kg: float = 0.2
    """Push-off energy above which assistance feels pushy [J/kg]."""
    w_pushy: float = 1.2
    """Comfort loss per 0.05 J/kg above pushy_j_per_kg, squared [-]."""
    assist_mid_j_per_kg: float = 0.12
    """Push-off energy felt as half of full assistance (logistic psychometric curve) [J/kg]."""
    assist_width_j_per_kg: float = 0.04
    """Width of that logistic curve [J/kg]."""
    late_onset_pct: float = 36.0
    """Onset beyond which push-off feels late and less assistive [% of cycle]."""
    w_late: float = 0.6
    """Assistance loss per 8 % of cycle beyond late_onset_pct [-]."""


@dataclass(frozen=True)
class RatingScale:
    """How this participant uses the 0-10 scales (individual scale use) and rating noise."""

    comfort_range: tuple[float, float] = (1.0, 9.0)
    """Comfort score of the worst and of an ideal configuration [points]."""
    assistance_range: tuple[float, float] = (0.5, 9.5)
    """Assistance score with no and with full felt assistance [points]."""
    carry_over: float = 0.25
    """Weight of the previous block's score in the current one (anchoring) [-]."""
    noise_sd: float = 0.7
    """Rating noise sd [points] (repeat-rating noise of about half to one point)."""


def comfort_loss(p: FloatArray, felt: FeltGait, pref: Preference) -> FloatArray:
    """Comfort loss L_c >= 0, shape (n_blocks,); p has shape (n_blocks, 3)."""
    damp = ((p[:, 0] - pref.d_pref) / pref.d_width) ** 2
    slap = (np.maximum(0.0, -felt.drop_deg - pref.slap_deg) / 5.0) ** 2
    timing = ((felt.push_off_onset_pct - pref.onset_pref_pct) / pref.onset_width_pct) ** 2
    pushy = (np.maximum(0.0, felt.push_off_energy_j_per_kg - pref.pushy_j_per_kg) / 0.05) ** 2
    return pref.w_damp * damp + pref.w_slap * slap + pref.w_timing * timing + pref.w_pushy * pushy


def assistance_level(felt: FeltGait, pref: Preference) -> FloatArray:
    """Felt assistance in (0, 1): a logistic psychometric curve of push-off energy (it
    saturates: diminishing returns above its midpoint), discounted when push-off is late."""
    energy = felt.push_off_energy_j_per_kg
    help_ = 1.0 / (1.0 + np.exp(-(energy - pref.assist_mid_j_per_kg) / pref.assist_width_j_per_kg))
    late = pref.w_late * np.maximum(0.0, felt.push_off_onset_pct - pref.late_onset_pct) / 8.0
    return help_ * np.exp(-late)


def noise_free_scores(
    p: FloatArray, felt: FeltGait, pref: Preference, scale: RatingScale
) -> tuple[FloatArray, FloatArray]:
    """Latent (continuous, no carry-over, no noise) comfort and assistance scores [points].

    comfort = lo + (hi - lo) exp(-L_c); assistance = lo + (hi - lo) A.
    """
    c_lo, c_hi = scale.comfort_range
    a_lo, a_hi = scale.assistance_range
    comfort = c_lo + (c_hi - c_lo) * np.exp(-comfort_loss(p, felt, pref))
    assist = a_lo + (a_hi - a_lo) * assistance_level(felt, pref)
    return comfort, assist


def rate(
    p: FloatArray,
    felt: FeltGait,
    pref: Preference,
    scale: RatingScale,
    rng: np.random.Generator,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Integer 0-10 comfort and assistance ratings per block, in walking order."""
    latent_c, latent_a = noise_free_scores(p, felt, pref, scale)
    out = []
    for latent in (latent_c, latent_a):
        felt_score = latent.copy()
        for k in range(1, latent.size):
            felt_score[k] = (1 - scale.carry_over) * latent[k] + scale.carry_over * felt_score[
                k - 1
            ]
        noisy = felt_score + rng.normal(0.0, scale.noise_sd, latent.size)
        # the participant answers on a bounded 0-10 scale
        out.append(np.clip(np.rint(noisy), 0, 10).astype(np.int64))
    return out[0], out[1]


def rate_block(
    latent: tuple[float, float],
    anchor: tuple[float, float] | None,
    scale: RatingScale,
    rng: np.random.Generator,
) -> tuple[int, int]:
    """Integer 0-10 comfort and assistance of ONE block from its latent scores.

    With an anchor (the previous block's felt scores), the felt score is
    (1 - carry_over) latent + carry_over anchor, as in `rate`; then Gaussian noise (comfort's
    draw first, then assistance's), rounding and the bounded scale.
    """
    out = []
    for j in range(2):
        felt = (
            latent[j]
            if anchor is None
            else ((1 - scale.carry_over) * latent[j] + scale.carry_over * anchor[j])
        )
        noisy = felt + float(rng.normal(0.0, scale.noise_sd))
        out.append(int(np.clip(np.rint(noisy), 0, 10)))
    return out[0], out[1]
