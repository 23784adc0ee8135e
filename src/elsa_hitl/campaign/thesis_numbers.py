"""Numbers the thesis reports for its real participant (Chapter 8, Appendices C-G).

They are quoted beside this run's values in the book and are never used to fit or tune
anything. Units follow this project's metrics: saturation shares and the relative RMSE are
fractions (the thesis prints percentages), sensitivities are in normalised action per
normalised feature, S entries in the normalised units of Eq. 5.12.

Keys are the validation metric names of `elsa_hitl.learn.validate` with the S_aa diagonal flattened
into S_aa_d_plant, S_aa_theta_trig and S_aa_tau_lim (see `flat_metrics`). Which axis each
table belongs to, its tested values and baseline value live in the axis registry
(`elsa_hitl.campaign.axes`); this module only holds the transcribed numbers.
"""

from __future__ import annotations

from typing import Any

BASELINE: dict[str, float] = {
    "bellman_rmse": 1.18,
    "relative_rmse": 0.185,
    "mean_immediate_cost": 6.4,
    "residual_mean": 0.088,
    "residual_sd": 1.177,
    "saturation_d_plant": 0.168,
    "saturation_theta_trig": 0.005,
    "saturation_tau_lim": 0.684,
    "saturation_tau_lim_upper": 0.684,
    "saturated_at_least_one": 0.697,
    "saturation_budget": 0.857,
    "sensitivity_median": 2.85,
    "sensitivity_p95": 13.87,
    "sensitivity_max": 24.48,
    "cv_train_rmse": 1.610,
    "cv_val_rmse": 2.669,
    "cv_overfit_ratio": 1.83,
    "S_frobenius": 35.31,
    "S11": 32.85,
    "S_aa_d_plant": 0.609,
    "S_aa_theta_trig": 2.865,
    "S_aa_tau_lim": 0.589,
}
"""The thesis's baseline (Sections 8.1-8.3, Tables 8.1, D.1, E.1, F.1, G.1)."""

SECTION_8_2: dict[str, dict[str, float]] = {
    # Section 8.2 and Appendix C report only the tau5 variant in numbers
    "1,1,5": {
        "saturation_tau_lim": 0.060,
        "saturation_d_plant": 0.265,
        "saturated_at_least_one": 0.31,
        "saturation_budget": 0.343,
        "sensitivity_median": 5.79,
        "sensitivity_p95": 9.22,
        "S_aa_d_plant": 0.51,
        "S_aa_tau_lim": 2.93,
        "S_corr_baseline": 0.91,
    },
    "1,3,5": {},
    "1,5,5": {},
}
"""R_a_per_dim_scale (Section 8.2 and Appendix C): only the tau5 variant (1,1,5) is reported in
numbers; the other two appear in Figures 8.7-8.9 and C.1 only.
Keys: tested value in its axis's key spelling (`campaign.axes.Axis.key`)."""

TABLE_8_1: dict[str, dict[str, float]] = {
    "0": {
        "saturated_at_least_one": 0.769,
        "saturation_tau_lim": 0.736,
        "saturation_d_plant": 0.121,
        "sensitivity_p95": 27.5,
        "sensitivity_max": 51.2,
        "cv_overfit_ratio": 2.05,
    },
    "0.25": {
        "saturated_at_least_one": 0.543,
        "saturation_tau_lim": 0.512,
        "saturation_d_plant": 0.180,
        "sensitivity_p95": 12.8,
        "sensitivity_max": 20.9,
        "cv_overfit_ratio": 1.89,
    },
    "0.75": {
        "saturated_at_least_one": 0.920,
        "saturation_tau_lim": 0.920,
        "saturation_d_plant": 0.158,
        "sensitivity_p95": 7.3,
        "sensitivity_max": 16.7,
        "cv_overfit_ratio": 2.19,
    },
    "1": {
        "saturated_at_least_one": 1.000,
        "saturation_tau_lim": 0.612,
        "saturation_d_plant": 0.979,
        "sensitivity_p95": 67.8,
        "sensitivity_max": 700.7,
        "cv_overfit_ratio": 2.57,
        "S_aa_d_plant": 0.009,
        "S_aa_theta_trig": 0.554,
        "S_aa_tau_lim": 0.076,
    },
}
"""lambda_h (Table 8.1; the S_aa diagonal at lambda_h = 1 from Section 8.3.1).
Keys: tested value in its axis's key spelling (`campaign.axes.Axis.key`)."""

TABLE_D_1: dict[str, dict[str, float]] = {
    "0": {
        "bellman_rmse": 1.19,
        "relative_rmse": 0.184,
        "saturated_at_least_one": 0.861,
        "saturation_tau_lim": 0.859,
        "saturation_d_plant": 0.145,
        "sensitivity_p95": 11.76,
        "cv_overfit_ratio": 2.14,
        "S_aa_d_plant": 0.734,
        "S_aa_theta_trig": 2.672,
        "S_aa_tau_lim": 0.488,
    },
    "0.25": {
        "bellman_rmse": 1.13,
        "relative_rmse": 0.175,
        "saturated_at_least_one": 0.766,
        "saturation_tau_lim": 0.751,
        "saturation_d_plant": 0.143,
        "sensitivity_p95": 14.82,
        "cv_overfit_ratio": 1.85,
        "S_aa_d_plant": 0.727,
        "S_aa_theta_trig": 2.690,
        "S_aa_tau_lim": 0.465,
    },
    "0.75": {
        "bellman_rmse": 1.57,
        "relative_rmse": 0.247,
        "saturated_at_least_one": 0.736,
        "saturation_tau_lim": 0.608,
        "saturation_d_plant": 0.348,
        "sensitivity_p95": 18.67,
        "cv_overfit_ratio": 1.58,
        "S_aa_d_plant": 0.527,
        "S_aa_theta_trig": 2.515,
        "S_aa_tau_lim": 0.713,
    },
    "1": {
        "bellman_rmse": 1.61,
        "relative_rmse": 0.255,
        "saturated_at_least_one": 0.505,
        "saturation_tau_lim": 0.344,
        "saturation_d_plant": 0.332,
        "sensitivity_p95": 15.36,
        "cv_overfit_ratio": 1.51,
        "S_aa_d_plant": 0.454,
        "S_aa_theta_trig": 2.760,
        "S_aa_tau_lim": 0.938,
    },
}
"""alpha (Table D.1).
Keys: tested value in its axis's key spelling (`campaign.axes.Axis.key`)."""

TABLE_E_1: dict[str, dict[str, float]] = {
    "0.8": {
        "bellman_rmse": 1.67,
        "relative_rmse": 0.261,
        "saturated_at_least_one": 0.577,
        "saturation_tau_lim": 0.532,
        "saturation_d_plant": 0.188,
        "sensitivity_p95": 11.04,
        "cv_overfit_ratio": 2.08,
        "S_frobenius": 23.65,
        "S11": 19.55,
    },
    "0.85": {
        "bellman_rmse": 1.32,
        "relative_rmse": 0.207,
        "saturated_at_least_one": 0.628,
        "saturation_tau_lim": 0.605,
        "saturation_d_plant": 0.175,
        "sensitivity_p95": 13.21,
        "cv_overfit_ratio": 2.04,
        "S_frobenius": 26.36,
        "S11": 22.93,
    },
    "0.95": {
        "bellman_rmse": 1.52,
        "relative_rmse": 0.238,
        "saturated_at_least_one": 0.761,
        "saturation_tau_lim": 0.629,
        "saturation_d_plant": 0.366,
        "sensitivity_p95": 21.66,
        "cv_overfit_ratio": 1.84,
        "S_frobenius": 81.39,
        "S11": 80.65,
    },
}
"""gamma (Table E.1).
Keys: tested value in its axis's key spelling (`campaign.axes.Axis.key`)."""

TABLE_F_1: dict[str, dict[str, float]] = {
    "inverse_variance": {
        "bellman_rmse": 1.155,
        "relative_rmse": 0.205,
        "saturation_tau_lim": 0.648,
        "saturation_d_plant": 0.128,
        "saturated_at_least_one": 0.669,
        "sensitivity_median": 3.52,
        "sensitivity_p95": 15.39,
        "cv_overfit_ratio": 1.890,
    },
}
"""feature_weights (Table F.1).
Keys: tested value in its axis's key spelling (`campaign.axes.Axis.key`)."""

TABLE_G_1: dict[str, dict[str, float]] = {
    **{
        v: {
            "bellman_rmse": 1.180,
            "saturated_at_least_one": 0.6971,
            "sensitivity_median": 2.85,
            "sensitivity_p95": 13.87,
            "cv_train_rmse": 1.610,
            "cv_val_rmse": 2.669,
            "cv_overfit_ratio": 1.83,
            "S_frobenius": 35.31,
            "S11": 32.85,
        }
        for v in ("1e-05", "0.0001", "0.001")
    },
    "0.01": {
        "bellman_rmse": 1.180,
        "saturated_at_least_one": 0.6971,
        "sensitivity_median": 2.85,
        "sensitivity_p95": 13.87,
        "cv_train_rmse": 1.606,
        "cv_val_rmse": 2.667,
        "cv_overfit_ratio": 1.83,
        "S_frobenius": 35.30,
        "S11": 32.85,
    },
    "0.1": {
        "bellman_rmse": 1.179,
        "saturated_at_least_one": 0.6971,
        "sensitivity_median": 2.85,
        "sensitivity_p95": 13.87,
        "cv_train_rmse": 1.598,
        "cv_val_rmse": 2.672,
        "cv_overfit_ratio": 1.84,
        "S_frobenius": 35.27,
        "S11": 32.82,
    },
    "1": {
        "bellman_rmse": 1.174,
        "saturated_at_least_one": 0.6942,
        "sensitivity_median": 2.84,
        "sensitivity_p95": 13.86,
        "cv_train_rmse": 1.579,
        "cv_val_rmse": 2.890,
        "cv_overfit_ratio": 1.95,
        "S_frobenius": 35.00,
        "S11": 32.54,
    },
    "10": {
        "bellman_rmse": 1.163,
        "saturated_at_least_one": 0.6923,
        "sensitivity_median": 2.89,
        "sensitivity_p95": 13.70,
        "cv_train_rmse": 1.305,
        "cv_val_rmse": 2.556,
        "cv_overfit_ratio": 2.01,
        "S_frobenius": 32.91,
        "S11": 30.40,
    },
}
"""lambda_reg (Table G.1).
Keys: tested value in its axis's key spelling (`campaign.axes.Axis.key`)."""

TABLE_8_2: dict[str, str] = {
    "R_a_per_dim_scale": "adopt (x5 on tau_lim)",
    "lambda_h": "keep 0.5",
    "alpha": "keep 0.5",
    "gamma": "keep 0.9",
    "feature_weights": "keep uniform",
    "lambda_reg": "keep 0",
}
"""The thesis's decision per ablation axis (Table 8.2, Section 8.4)."""


def flat_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """A metrics dict with the S_aa diagonal also as three scalar keys."""
    out = dict(metrics)
    diag = metrics.get("S_aa_diagonal")
    if diag is not None:
        for name, v in zip(("d_plant", "theta_trig", "tau_lim"), diag, strict=True):
            out[f"S_aa_{name}"] = float(v)
    return out
