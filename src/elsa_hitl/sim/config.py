"""The configuration of a virtual participant: gait, variability, drift, sensor, corruption.

Frozen dataclasses with one docstring per field; `VirtualParticipantConfig` gathers them with
the protocol, the rating model, the device and the body model (the `acquire` section of
params.yaml maps onto it through `recording.virtual_config`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from elsa_hitl.device import Actuator, FixedController
from elsa_hitl.sim.ankle_model import BodyModel
from elsa_hitl.sim.protocol import ProtocolConfig
from elsa_hitl.sim.ratings import Preference, RatingScale

CORRUPTIONS = ("missed_hs", "double_hs", "dropout")


@dataclass(frozen=True)
class GaitConfig:
    """The participant's unperturbed gait."""

    mass_kg: float = 75.0
    """Body mass [kg]."""
    speed_kmh: float = 1.0
    """Treadmill speed [km/h]; 1.0 km/h is the speed of the bundled healthy reference."""
    stride_s_at_ref: float = 1.8
    """Stride time at the reference speed of 1 km/h [s]."""
    stride_speed_exponent: float = 0.45
    """Stride time scales as (speed / 1 km/h)^-exponent (stride frequency rises with roughly
    the square root of speed at slow walking) [-]."""
    stance_frac: float = 0.64
    """Stance share of the cycle; 0.64 is the healthy toe-off at 1 km/h (Moreira P1 GRF)."""
    theta_hs_deg: float = 0.5
    """Ankle angle at heel strike [deg]."""
    contact_angle_deg: float = 16.0
    """Foot-to-ground angle at initial contact [deg]."""
    progression_amp_deg: float = 32.0
    """Shank progression over the flat foot, MPA to the healthy dorsiflexion peak [deg]."""

    @property
    def stride_s(self) -> float:
        """Mean stride time at the configured speed [s]."""
        return float(self.stride_s_at_ref * (self.speed_kmh / 1.0) ** (-self.stride_speed_exponent))


@dataclass(frozen=True)
class Variability:
    """Stride-to-stride variability: AR(1) across consecutive cycles with coefficient ``ar``."""

    ar: float = 0.5
    """Lag-one autocorrelation of the cycle perturbations [-]."""
    stride_cv: float = 0.025
    """Coefficient of variation of stride time [-]."""
    stance_frac_sd: float = 0.008
    """Sd of the stance share [-]."""
    progression_cv: float = 0.02
    """Coefficient of variation of the progression amplitude [-]."""
    load_cv: float = 0.02
    """Coefficient of variation of limb load [-]."""
    theta_hs_sd_deg: float = 0.8
    """Sd of the heel-strike angle [deg]."""
    contact_sd_deg: float = 1.0
    """Sd of the foot-ground contact angle [deg]."""


@dataclass(frozen=True)
class Drift:
    """Slow changes across the session and after each parameter change."""

    fatigue_stride: float = 0.03
    """Relative stride-time increase from the first to the last cycle of the session [-]."""
    fatigue_load: float = -0.03
    """Relative limb-load change over the session [-]."""
    adaptation_cycles: float = 6.0
    """Time constant of the re-adaptation after a parameter change [cycles]."""
    adaptation_stride: float = 0.04
    """Relative stride-time increase on the first cycle after a change (caution) [-]."""
    adaptation_progression: float = -0.05
    """Relative progression change on the first cycle after a change [-]."""


@dataclass(frozen=True)
class SensorModel:
    """Telemetry acquisition: sampling, noise and quantisation."""

    sample_rate_hz: float = 500.0
    """Telemetry sample rate (ELSA-like) [Hz]."""
    angle_noise_deg: float = 0.05
    """White noise on the joint angle [deg]."""
    angle_lsb_deg: float = 360.0 / 16384
    """Angle quantisation step (14-bit absolute encoder) [deg]."""
    torque_noise_nm: float = 0.6
    """White noise on the torque reconstructed from actuation [N m]."""
    torque_lsb_nm: float = 0.01
    """Torque quantisation step [N m]."""
    velocity_noise_dps: float = 1.5
    """White noise on the encoder velocity [deg/s]."""
    lead_s: float = 0.4
    """Recording before the first heel strike of a block [s]."""
    tail_s: float = 0.3
    """Recording after the last heel strike of a block [s]."""


@dataclass(frozen=True)
class CorruptionModel:
    """Rates of corrupted cycles, drawn independently per cycle (one kind at most)."""

    p_missed_hs: float = 0.012
    """Heel strike missed by the controller: it stays in swing mode for the stance."""
    p_double_hs: float = 0.015
    """Spurious second heel-strike detection shortly after the real one (state-channel glitch)."""
    p_dropout: float = 0.02
    """Telemetry dropout: a run of empty samples inside the cycle."""
    dropout_s: tuple[float, float] = (0.03, 0.15)
    """Range of dropout durations [s]."""
    double_hs_delay_s: tuple[float, float] = (0.05, 0.12)
    """Range of delays of the spurious heel strike [s]."""
    double_hs_gap_s: tuple[float, float] = (0.016, 0.04)
    """Range of the spurious swing blip before it [s]."""


@dataclass(frozen=True)
class VirtualParticipantConfig:
    """Everything that defines one simulated session (the `acquire` section maps onto it)."""

    participant_id: str = "VP01"
    side: str = "right"
    seed: int = 20240601
    gait: GaitConfig = field(default_factory=GaitConfig)
    variability: Variability = field(default_factory=Variability)
    drift: Drift = field(default_factory=Drift)
    sensor: SensorModel = field(default_factory=SensorModel)
    corruption: CorruptionModel = field(default_factory=CorruptionModel)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    preference: Preference = field(default_factory=Preference)
    scale: RatingScale = field(default_factory=RatingScale)
    controller: FixedController = field(default_factory=FixedController)
    actuator: Actuator = field(default_factory=Actuator)
    body: BodyModel = field(default_factory=BodyModel)
