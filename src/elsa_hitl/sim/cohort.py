"""A virtual cohort: N seeded participants drawn from a documented population.

Member 0 is VP01, the default virtual participant of the pipeline (`recording.virtual_config()`,
unchanged). Members 1..N-1 are drawn from `Population`, one independent generator per member
(`numpy.random.SeedSequence(seed).spawn`), so member i is the same whatever N is.

What varies, and why (the ranges are the fields of `Population`; sources in their docstrings):

* body and gait at slow treadmill speed (transtibial and transfemoral users): body mass,
  treadmill speed, stride time, stance share of the prosthetic side, shank progression, foot
  contact and heel-strike angles, and stride-to-stride variability;
* the ankle's interaction with the controller: the heel lever of the body-load moment in the
  heel rocker (foot and shoe; how deep `d_plant` lets the foot drop) and the shank
  progression over the flat foot (when `theta_trig` fires);
* the latent preference of the rating model: preferred damping, push-off timing, tolerance of
  assistance (the energy at which push-off turns pushy), how assistance is perceived, scale
  use, carry-over and rating noise.

Archetypes make some participants hard on purpose: ``flat`` (wide, weak preferences: a flat
objective), ``narrow`` (sharp preferences: a narrow optimum), ``noisy`` (a rater with 1.2-1.8
points of repeat noise). Preferred damping and the pushy threshold reach beyond what the box
(Table 5.2) can deliver, so that some optima sit on a bound and others inside.

This module is part of the simulator (ground truth); no learning code may import it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd

from elsa_hitl.sim.participant import VirtualParticipantConfig
from elsa_hitl.sim.recording import virtual_config

Level = Literal["transtibial", "transfemoral"]
Range = tuple[float, float]
ARCHETYPES = ("flat", "narrow", "noisy")


@dataclass(frozen=True)
class Population:
    """Ranges of the cohort's traits (uniform draws unless said); level-specific where two."""

    share_transfemoral: float = 0.3
    """Share of transfemoral users (the rest transtibial) [-]. ELSA is an ankle; both levels use
    prosthetic ankles, transfemoral users walk slower and more variably (Waters et al. 1976)."""
    mass_kg: Range = (60.0, 105.0)
    """Body mass [kg]; assumption spanning the cohorts of prosthetic-gait studies (e.g. Nolan
    et al. 2003, Parker et al. 2013, means about 75-85 kg)."""
    speed_kmh: Range = (0.8, 1.2)
    """Treadmill speed [km/h]: slow walking as in the thesis's protocol (1 km/h), within the
    tolerance of the bundled 1 km/h Moreira et al. (2021) reference (0.25 km/h)."""
    stride_s_at_ref_tt: Range = (1.6, 1.95)
    """Stride time at 1 km/h, transtibial [s] (design plausibility band 1.5-2.1 s)."""
    stride_s_at_ref_tf: Range = (1.8, 2.1)
    """Stride time at 1 km/h, transfemoral [s]: slower cadence (Waters et al. 1976)."""
    stance_frac_tt: Range = (0.61, 0.66)
    """Prosthetic-side stance share, transtibial [-]; shorter than the intact side
    (Nolan et al. 2003)."""
    stance_frac_tf: Range = (0.58, 0.63)
    """Prosthetic-side stance share, transfemoral [-]: more asymmetric (Nolan et al. 2003)."""
    progression_amp_deg: Range = (27.0, 36.0)
    """Shank progression over the flat foot [deg] (VP01: 32); how early `theta_trig` fires."""
    contact_angle_deg: Range = (12.0, 20.0)
    """Foot-to-ground angle at initial contact [deg] (VP01: 16)."""
    theta_hs_deg: Range = (-1.0, 2.0)
    """Ankle angle at heel strike [deg] (VP01: 0.5)."""
    heel_lever_m: Range = (0.045, 0.08)
    """Heel lever of the body-load moment at initial contact [m] (VP01: 0.06): foot size and
    shoe heel; a longer lever deepens the drop at a given `d_plant`."""
    variability_tt: Range = (0.7, 1.6)
    """Multiplier of VP01's stride-to-stride variability (stride CV 2.5 %), transtibial [-]:
    stride CV 1.8-4 % (healthy 1-3 %, Hausdorff 2005; higher after amputation, Parker et al.
    2013)."""
    variability_tf: Range = (1.2, 2.0)
    """The same multiplier, transfemoral [-] (stride CV 3-5 %)."""
    d_pref: Range = (-0.15, 0.65)
    """Preferred plantarflexion damping [N m/(deg/s)]; reaches beyond Table 5.2 (0-0.5) so that
    some participants want a bound (Zhang et al. 2017: individual optima differ widely)."""
    d_width: Range = (0.15, 0.35)
    """Damping tolerance [N m/(deg/s)]."""
    slap_deg: Range = (3.5, 7.0)
    """Drop beyond which the heel response feels like foot slap [deg]."""
    onset_pref_pct: Range = (22.0, 36.0)
    """Push-off onset that feels well timed [% of cycle]."""
    onset_width_pct: Range = (8.0, 16.0)
    """Timing tolerance [% of cycle]."""
    pushy_j_per_kg: Range = (0.09, 0.26)
    """Tolerance of assistance: push-off energy above which it feels pushy [J/kg]; above about
    0.21 J/kg (what 60 N m delivers) the participant never feels pushed."""
    w_pushy: Range = (0.8, 2.5)
    """Weight of pushiness [-]."""
    assist_mid_j_per_kg: Range = (0.08, 0.16)
    """Energy felt as half of full assistance [J/kg]."""
    late_onset_pct: Range = (32.0, 40.0)
    """Onset beyond which push-off feels late [% of cycle]."""
    comfort_lo: Range = (0.0, 2.5)
    """Scale use: comfort score of the worst configuration [points]."""
    comfort_hi: Range = (7.5, 10.0)
    """Scale use: comfort score of an ideal configuration [points]."""
    assistance_lo: Range = (0.0, 2.0)
    """Scale use: assistance score with no felt assistance [points]."""
    assistance_hi: Range = (8.0, 10.0)
    """Scale use: assistance score with full felt assistance [points]."""
    carry_over: Range = (0.1, 0.4)
    """Weight of the previous block's score (anchoring) [-]."""
    noise_sd: Range = (0.5, 1.0)
    """Repeat-rating noise [points] (design: about half to one point)."""
    noisy_sd: Range = (1.2, 1.8)
    """Rating noise of a ``noisy`` rater [points]."""
    flat_at: tuple[int, int] = (3, 7)
    """Members i with i % 7 == 3 are ``flat``: widths x 2.5, weights x 0.4 (assigned by index,
    not drawn, so that every cohort of 10 or more has each kind of hard participant)."""
    narrow_at: tuple[int, int] = (5, 7)
    """Members i with i % 7 == 5 are ``narrow``: widths x 0.5, weights x 1.5."""
    noisy_at: tuple[int, int] = (2, 5)
    """Members i with i % 5 == 2 are ``noisy`` raters (noise from noisy_sd)."""


@dataclass(frozen=True)
class Member:
    """One participant of the cohort."""

    index: int
    """Position in the cohort; 0 is VP01."""
    config: VirtualParticipantConfig
    """Everything the simulator needs (participant_id, seed, gait, body, preference, scale...)."""
    level: Level
    """Amputation level."""
    archetypes: tuple[str, ...]
    """Hard-participant labels among ARCHETYPES (empty: ordinary)."""

    @property
    def id(self) -> str:
        """Participant id (VP01 for member 0, VC02, VC03, ... for the others)."""
        return self.config.participant_id


def _u(rng: np.random.Generator, r: Range) -> float:
    return float(rng.uniform(r[0], r[1]))


def draw_member(index: int, rng: np.random.Generator, pop: Population, seed: int) -> Member:
    """Member `index` (>= 1) from its own generator; `seed` becomes its session seed."""
    base = virtual_config()
    level: Level = "transfemoral" if rng.random() < pop.share_transfemoral else "transtibial"
    tf = level == "transfemoral"
    flat = index % pop.flat_at[1] == pop.flat_at[0]
    narrow = (not flat) and index % pop.narrow_at[1] == pop.narrow_at[0]
    noisy = index % pop.noisy_at[1] == pop.noisy_at[0]
    archetypes = tuple(
        name for name, on in zip(ARCHETYPES, (flat, narrow, noisy), strict=True) if on
    )
    gait = dataclasses.replace(
        base.gait,
        mass_kg=round(_u(rng, pop.mass_kg), 1),
        speed_kmh=round(_u(rng, pop.speed_kmh), 2),
        stride_s_at_ref=_u(rng, pop.stride_s_at_ref_tf if tf else pop.stride_s_at_ref_tt),
        stance_frac=_u(rng, pop.stance_frac_tf if tf else pop.stance_frac_tt),
        progression_amp_deg=_u(rng, pop.progression_amp_deg),
        contact_angle_deg=_u(rng, pop.contact_angle_deg),
        theta_hs_deg=_u(rng, pop.theta_hs_deg),
    )
    vf = _u(rng, pop.variability_tf if tf else pop.variability_tt)
    v = base.variability
    variability = dataclasses.replace(
        v,
        stride_cv=v.stride_cv * vf,
        stance_frac_sd=v.stance_frac_sd * vf,
        progression_cv=v.progression_cv * vf,
        load_cv=v.load_cv * vf,
        theta_hs_sd_deg=v.theta_hs_sd_deg * vf,
        contact_sd_deg=v.contact_sd_deg * vf,
    )
    body = dataclasses.replace(base.body, l_heel=_u(rng, pop.heel_lever_m))
    width = 2.5 if flat else (0.5 if narrow else 1.0)
    weight = 0.4 if flat else (1.5 if narrow else 1.0)
    pr = base.preference
    preference = dataclasses.replace(
        pr,
        d_pref=_u(rng, pop.d_pref),
        d_width=_u(rng, pop.d_width) * width,
        w_damp=pr.w_damp * weight,
        slap_deg=_u(rng, pop.slap_deg),
        w_slap=pr.w_slap * weight,
        onset_pref_pct=_u(rng, pop.onset_pref_pct),
        onset_width_pct=_u(rng, pop.onset_width_pct) * width,
        w_timing=pr.w_timing * weight,
        pushy_j_per_kg=_u(rng, pop.pushy_j_per_kg),
        w_pushy=_u(rng, pop.w_pushy) * weight,
        assist_mid_j_per_kg=_u(rng, pop.assist_mid_j_per_kg),
        assist_width_j_per_kg=pr.assist_width_j_per_kg * width,
        late_onset_pct=_u(rng, pop.late_onset_pct),
    )
    noise = _u(rng, pop.noisy_sd if noisy else pop.noise_sd)
    scale = dataclasses.replace(
        base.scale,
        comfort_range=(_u(rng, pop.comfort_lo), _u(rng, pop.comfort_hi)),
        assistance_range=(_u(rng, pop.assistance_lo), _u(rng, pop.assistance_hi)),
        carry_over=_u(rng, pop.carry_over),
        noise_sd=noise,
    )
    config = dataclasses.replace(
        base,
        participant_id=f"VC{index + 1:02d}",
        seed=seed,
        gait=gait,
        variability=variability,
        body=body,
        preference=preference,
        scale=scale,
    )
    return Member(index=index, config=config, level=level, archetypes=archetypes)


def make_cohort(
    n: int = 20, seed: int = 20260101, population: Population | None = None
) -> list[Member]:
    """N participants: VP01 (the default, unchanged) and N - 1 drawn from `population`.

    Deterministic per (seed, population); member i does not depend on n.
    """
    if n < 1:
        raise ValueError(f"a cohort needs at least one member, got n={n}")
    pop = population or Population()
    members = [Member(index=0, config=virtual_config(), level="transtibial", archetypes=())]
    children = np.random.SeedSequence(seed).spawn(n)
    for i in range(1, n):
        rng = np.random.default_rng(children[i])
        session_seed = int(children[i].generate_state(1, dtype=np.uint32)[0])
        members.append(draw_member(i, rng, pop, session_seed))
    return members


def cohort_table(members: list[Member]) -> pd.DataFrame:
    """One row per member: level, archetypes and the traits that vary (for the book)."""
    rows = []
    for m in members:
        c = m.config
        rows.append(
            {
                "participant": m.id,
                "level": m.level,
                "archetypes": ",".join(m.archetypes),
                "mass_kg": c.gait.mass_kg,
                "speed_kmh": c.gait.speed_kmh,
                "stride_s": c.gait.stride_s,
                "stance_frac": c.gait.stance_frac,
                "progression_amp_deg": c.gait.progression_amp_deg,
                "contact_angle_deg": c.gait.contact_angle_deg,
                "theta_hs_deg": c.gait.theta_hs_deg,
                "l_heel_m": c.body.l_heel,
                "stride_cv": c.variability.stride_cv,
                "d_pref": c.preference.d_pref,
                "d_width": c.preference.d_width,
                "onset_pref_pct": c.preference.onset_pref_pct,
                "pushy_j_per_kg": c.preference.pushy_j_per_kg,
                "assist_mid_j_per_kg": c.preference.assist_mid_j_per_kg,
                "comfort_range": c.scale.comfort_range,
                "assistance_range": c.scale.assistance_range,
                "carry_over": c.scale.carry_over,
                "noise_sd": c.scale.noise_sd,
                "seed": c.seed,
            }
        )
    return pd.DataFrame(rows)
