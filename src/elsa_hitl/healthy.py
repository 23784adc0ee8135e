"""Healthy ankle curves over the gait cycle (Moreira et al. 2021), used to calibrate the
virtual participant and to draw it against healthy gait.

Source: Moreira, Figueiredo, Fonseca, Vilas-Boas, Santos (2021) "Lower limb kinematic,
kinetic, and EMG data from young healthy humans during walking at controlled speeds",
Scientific Data 8:103 (CC BY 4.0); participant 1, 1.0 km/h, trials T2-T4, two strides each.
The bundled table `resources/healthy_ankle_moreira2021_P1_1kmh.csv` holds the mean and sd of
the six strides at every 1 % of the cycle, derived from those files by `derive_healthy_curves`
(a test re-derives it when `../shared/data` is present). The raw files are not in the project.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

GRAVITY = 9.81
"""Standard gravity [m/s^2]."""

BUNDLED_CURVES = "healthy_ankle_moreira2021_P1_1kmh.csv"
CURVE_COLUMNS = (
    "angle_deg_mean",
    "angle_deg_sd",
    "moment_nm_per_kg_mean",
    "moment_nm_per_kg_sd",
    "grf_z_per_bw_mean",
    "grf_z_per_bw_sd",
)


@dataclass(frozen=True)
class HealthyStrides:
    """Gait-cycle-normalised healthy strides.

    All arrays have shape (n_strides, n_samples) over 0-100 % of the cycle (heel strike to
    heel strike), with `percent` of shape (n_samples,).
    """

    percent: NDArray[np.float64]
    """Cycle percentage, 0-100 [%]."""
    angle_deg: NDArray[np.float64]
    """Sagittal ankle angle, dorsiflexion positive [deg]."""
    moment_nm_per_kg: NDArray[np.float64]
    """Ankle moment per body mass, plantarflexion positive [N m/kg]."""
    grf_z_per_bw: NDArray[np.float64]
    """Vertical ground reaction force per body weight [-]."""
    mass_kg: float
    """Body mass implied by torques.csv / torques_norm.csv [kg]."""
    labels: tuple[str, ...]
    """One label per stride, for example 'T2/St1'."""


def _read_csv_columns(path: Path, columns: list[str]) -> pd.DataFrame:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    table = pd.read_csv(path)
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}")
    return table


def load_moreira_csv_export(folder: Path) -> HealthyStrides:
    """Read the CSV re-export of Moreira P1 at 1 km/h (`T*/angles.csv`, `torques.csv`, ...).

    The files store the plantarflexor moment as negative; it is returned plantarflexion
    positive. GRF is divided by the body weight implied by torques / torques_norm.
    """
    trials = sorted(p for p in folder.glob("T*") if p.is_dir())
    if not trials:
        raise FileNotFoundError(f"{folder}: no trial folders T*/")
    angles, moments, grfs, labels, masses = [], [], [], [], []
    for trial in trials:
        for stride in ("St1", "St2"):
            col = f"{stride}_Ankle_X"
            a = _read_csv_columns(trial / "angles.csv", [col])[col].to_numpy(float)
            t_abs = _read_csv_columns(trial / "torques.csv", [col])[col].to_numpy(float)
            t_norm = _read_csv_columns(trial / "torques_norm.csv", [col])[col].to_numpy(float)
            gcol = f"{stride}_GRF_Z"
            g = _read_csv_columns(trial / "grf.csv", [gcol])[gcol].to_numpy(float)
            sel = np.abs(t_norm) > 0.2
            masses.append(float(np.median(t_abs[sel] / t_norm[sel])))
            angles.append(a)
            moments.append(-t_norm)
            grfs.append(g)
            labels.append(f"{trial.name}/{stride}")
    mass = float(np.mean(masses))
    n = len(angles[0])
    return HealthyStrides(
        percent=np.linspace(0.0, 100.0, n),
        angle_deg=np.array(angles),
        moment_nm_per_kg=np.array(moments),
        grf_z_per_bw=np.array(grfs) / (mass * GRAVITY),
        mass_kg=mass,
        labels=tuple(labels),
    )


def derive_healthy_curves(strides: HealthyStrides, n_points: int = 101) -> pd.DataFrame:
    """Mean and sd (ddof=1) of the strides at `n_points` evenly spaced cycle percentages.

    Returns a table with column `percent` and the columns of CURVE_COLUMNS, rounded to 4
    decimals (the precision of the bundled file).
    """
    pct = np.linspace(0.0, 100.0, n_points)
    out: dict[str, NDArray[np.float64]] = {"percent": pct}
    for name, data in (
        ("angle_deg", strides.angle_deg),
        ("moment_nm_per_kg", strides.moment_nm_per_kg),
        ("grf_z_per_bw", strides.grf_z_per_bw),
    ):
        resampled = np.array([np.interp(pct, strides.percent, row) for row in data])
        out[f"{name}_mean"] = resampled.mean(axis=0)
        out[f"{name}_sd"] = resampled.std(axis=0, ddof=1)
    return pd.DataFrame(out).round(4)


def bundled_healthy_curves() -> pd.DataFrame:
    """The bundled mean/sd healthy curves (101 points, see the module docstring)."""
    ref = resources.files("elsa_hitl") / "resources" / BUNDLED_CURVES
    with ref.open("r") as fh:
        table = pd.read_csv(fh)
    missing = [c for c in ("percent", *CURVE_COLUMNS) if c not in table.columns]
    if missing:
        raise ValueError(f"{BUNDLED_CURVES}: missing column(s) {missing}")
    return table


@dataclass(frozen=True)
class StanceShapes:
    """Stance-normalised shapes (u = t / T_stance in [0, 1]) derived from healthy curves."""

    u: NDArray[np.float64]
    """Stance fraction grid, shape (n,)."""
    load_share: NDArray[np.float64]
    """Share of body weight on the limb, GRF_z / BW clipped to [0, 1], shape (n,)."""
    progression: NDArray[np.float64]
    """Normalised shank progression over the flat foot, 0 at max plantarflexion (MPA) to 1
    at the healthy dorsiflexion peak, then held at 1, shape (n,)."""
    toe_off_percent: float
    """Healthy toe-off (GRF_z below 2 % BW after mid-stance) [% of cycle]."""
    u_mpa: float
    """Stance fraction of the healthy maximal plantarflexion after heel strike [-]."""
    u_peak: float
    """Stance fraction of the healthy dorsiflexion peak [-]."""
    u_cop_at_ankle: float
    """Stance fraction where the healthy ankle moment turns plantarflexor (centre of pressure
    passes under the ankle) [-]."""
    gamma: float
    """Exponent of the fitted progression shape 1 - (1 - x)^gamma [-]."""


def stance_shapes(curves: pd.DataFrame, n: int = 401) -> StanceShapes:
    """Derive the stance shapes the virtual participant uses from the healthy curves."""
    pct = curves["percent"].to_numpy(float)
    grf = curves["grf_z_per_bw_mean"].to_numpy(float)
    ang = curves["angle_deg_mean"].to_numpy(float)
    after_mid = (pct > 30.0) & (grf < 0.02)
    if not after_mid.any():
        raise ValueError("healthy curves: no toe-off found (GRF never falls below 2 % BW)")
    toe_off = float(pct[np.argmax(after_mid)])
    u = np.linspace(0.0, 1.0, n)
    pct_u = u * toe_off
    load = np.clip(np.interp(pct_u, pct, grf), 0.0, 1.0)
    early = pct <= 15.0
    i_mpa = int(np.argmin(np.where(early, ang, np.inf)))
    stance = pct <= toe_off
    i_peak = int(np.argmax(np.where(stance, ang, -np.inf)))
    mom = curves["moment_nm_per_kg_mean"].to_numpy(float)
    crossing = (pct > pct[i_mpa]) & (pct < 30.0) & (mom > 0.0)
    if not crossing.any():
        raise ValueError("healthy curves: the ankle moment never turns plantarflexor in stance")
    u_cross = float(pct[np.argmax(crossing)] / toe_off)
    # shank progression: 1 - (1 - x)^gamma from MPA to the peak, gamma fitted by least
    # squares to the healthy rise (a smooth monotone stand-in for the measured rise)
    sel = (pct >= pct[i_mpa]) & (pct <= pct[i_peak])
    x_h = (pct[sel] - pct[i_mpa]) / (pct[i_peak] - pct[i_mpa])
    y_h = (ang[sel] - ang[i_mpa]) / (ang[i_peak] - ang[i_mpa])
    gammas = np.linspace(1.0, 4.0, 301)
    sse = [float(np.sum((1.0 - (1.0 - x_h) ** g - y_h) ** 2)) for g in gammas]
    gamma = float(gammas[int(np.argmin(sse))])
    x_u = np.clip((pct_u - pct[i_mpa]) / (pct[i_peak] - pct[i_mpa]), 0.0, 1.0)
    prog = 1.0 - (1.0 - x_u) ** gamma
    return StanceShapes(
        u=u,
        load_share=load,
        progression=prog,
        toe_off_percent=toe_off,
        u_mpa=float(pct[i_mpa] / toe_off),
        u_peak=float(pct[i_peak] / toe_off),
        u_cop_at_ankle=u_cross,
        gamma=gamma,
    )


BUNDLED_PROSTHESIS = "ankle_torque_quesada2016_falisse.csv"


def derive_prosthesis_profiles(experimental_data_mat: Path) -> pd.DataFrame:
    """Quesada, Caputo and Collins (2016) emulator ankle-torque profiles and the Falisse adult
    walking ankle angle, from 3dpredictsim's ExperimentalData.mat (MIT licence).

    Returns 100 rows (0-99 % of the cycle): `quesada_1..6` [N m/kg, plantarflexion positive;
    stored negative in the file], `falisse_angle_deg` (mean), `falisse_moment_nm_per_kg`
    (mean ankle moment / 62 kg, plantarflexion positive).
    """
    from scipy.io import loadmat

    if not experimental_data_mat.is_file():
        raise FileNotFoundError(f"{experimental_data_mat}: file not found")
    data = loadmat(experimental_data_mat, simplify_cells=True)["ExperimentalData"]
    quesada = -np.asarray(data["Quesada_2016_SuppData"]["ankleTorqueData"]["all"], dtype=float)
    q = data["Q"]["subject1"]["Qs"]
    angle = np.asarray(q["mean"], dtype=float)[:, list(q["colheaders"]).index("ankle_angle")]
    t = data["Torques"]["subject1"]
    moment = np.asarray(t["mean"], dtype=float).reshape(100, -1)[
        :, list(t["colheaders"]).index("ankle_angle")
    ]
    out = pd.DataFrame({"percent": np.arange(100, dtype=float)})
    for k in range(quesada.shape[1]):
        out[f"quesada_{k + 1}"] = quesada[:, k]
    out["falisse_angle_deg"] = angle
    out["falisse_moment_nm_per_kg"] = -moment / 62.0
    return out.round(5)


def bundled_prosthesis_profiles() -> pd.DataFrame:
    """The bundled table of derive_prosthesis_profiles (see its docstring for the sources)."""
    ref = resources.files("elsa_hitl") / "resources" / BUNDLED_PROSTHESIS
    with ref.open("r") as fh:
        return pd.read_csv(fh)


def torque_shape_landmarks(
    percent: NDArray[np.float64], torque: NDArray[np.float64]
) -> tuple[float, float]:
    """(% of cycle of the peak plantarflexion torque, % where it falls back below 5 % of the
    peak after it) of one torque-over-the-cycle curve."""
    i = int(np.argmax(torque))
    after = np.flatnonzero(torque[i:] < 0.05 * torque[i])
    end = float(percent[i + after[0]]) if after.size else float(percent[-1])
    return float(percent[i]), end


@functools.cache
def bundled_stance_shapes() -> StanceShapes:
    """`stance_shapes` of the bundled healthy curves, derived once per process: every
    simulated block needs them, and reading the table and fitting the progression exponent
    cost about 2 ms a call, more than a walked block's resampling. The bundled table is a
    fixed package resource, so the shapes cannot change; their arrays are read-only, since
    every caller shares them."""
    shapes = stance_shapes(bundled_healthy_curves())
    for f in dataclasses.fields(shapes):
        value = getattr(shapes, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return shapes
