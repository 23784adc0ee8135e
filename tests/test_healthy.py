"""Bundled healthy curves and the stance shapes derived from them."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.healthy import (
    bundled_healthy_curves,
    derive_healthy_curves,
    load_moreira_csv_export,
    stance_shapes,
)
from elsa_hitl.sim.checks import HEALTHY_PEAK_TORQUE_NM_PER_KG, HEALTHY_PUSH_OFF_ENERGY_J_PER_KG
from tests.conftest import shared_path


def test_bundled_curves_rederive_from_shared_data():
    strides = load_moreira_csv_export(shared_path("moreira2021_P1_1kmh"))
    assert len(strides.labels) == 6
    assert strides.mass_kg == pytest.approx(66.2, abs=0.1)  # README: about 66.2 kg
    pd.testing.assert_frame_equal(
        derive_healthy_curves(strides), bundled_healthy_curves(), atol=1e-4
    )


def test_healthy_push_off_constants_from_shared_data():
    """1.39 N m/kg and 0.29 J/kg: mean over strides of the peak plantarflexion moment and of
    the integral of moment x angular velocity from the onset of positive power until it ends."""
    s = load_moreira_csv_export(shared_path("moreira2021_P1_1kmh"))
    peaks, energies = [], []
    for ang, mom in zip(s.angle_deg, s.moment_nm_per_kg, strict=True):
        peaks.append(mom.max())
        dtheta = -np.gradient(np.deg2rad(ang))  # plantarflexion per sample [rad]
        power = mom * dtheta  # per sample; sum = integral of P dt, independent of stride time
        i_max = 300 + int(np.argmax(power[300:700]))  # push-off burst in late stance
        start = i_max - int(np.argmax(power[i_max::-1] <= 0)) + 1  # onset of positive power
        stop = i_max + int(np.argmax(power[i_max:] <= 0))  # back to <= 0
        energies.append(power[start:stop].sum())
    assert np.mean(peaks) == pytest.approx(HEALTHY_PEAK_TORQUE_NM_PER_KG, abs=0.01)
    assert np.mean(energies) == pytest.approx(HEALTHY_PUSH_OFF_ENERGY_J_PER_KG, abs=0.02)


def test_stance_shapes_are_biomechanically_sensible():
    sh = stance_shapes(bundled_healthy_curves())
    assert 60 <= sh.toe_off_percent <= 68  # toe-off near 64 % at 1 km/h
    assert 0.0 < sh.u_mpa < 0.1 and 0.6 < sh.u_peak < 0.8
    assert 0.1 < sh.u_cop_at_ankle < 0.2
    assert (
        np.all(np.diff(sh.progression) >= 0) and sh.progression[0] == 0 and sh.progression[-1] == 1
    )
    assert sh.load_share.max() <= 1.0 and sh.load_share[np.abs(sh.u - 0.5).argmin()] > 0.9
    assert sh.load_share[-1] < 0.05


def test_bad_export_folder_is_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="no trial folders"):
        load_moreira_csv_export(tmp_path)
    (tmp_path / "T1").mkdir()
    pd.DataFrame({"x": [1]}).to_csv(tmp_path / "T1" / "angles.csv", index=False)
    with pytest.raises(ValueError, match=r"angles.csv: missing column\(s\) \['St1_Ankle_X'\]"):
        load_moreira_csv_export(tmp_path)


def test_bundled_prosthesis_profiles_rederive_from_shared_data():
    from elsa_hitl.healthy import bundled_prosthesis_profiles, derive_prosthesis_profiles

    mat = shared_path("falisse_3dpredictsim", "ExperimentalData.mat")
    pd.testing.assert_frame_equal(
        derive_prosthesis_profiles(mat), bundled_prosthesis_profiles(), atol=1e-5
    )


def test_prosthesis_profiles_are_push_off_shaped():
    from elsa_hitl.healthy import bundled_prosthesis_profiles, torque_shape_landmarks

    p = bundled_prosthesis_profiles()
    for col in [c for c in p.columns if c.startswith("quesada_")]:
        peak, end = torque_shape_landmarks(p["percent"].to_numpy(), p[col].to_numpy())
        assert 44 <= peak <= 54 and 56 <= end <= 66  # peak near 50 %, back to zero near 60 %
        assert 1.2 <= p[col].max() <= 1.8  # N m/kg, plantarflexion positive


def test_bundled_stance_shapes_are_derived_once_and_read_only():
    from elsa_hitl.healthy import bundled_stance_shapes

    shapes = bundled_stance_shapes()
    assert bundled_stance_shapes() is shapes  # once per process
    fresh = stance_shapes(bundled_healthy_curves())
    for field in dataclasses.fields(fresh):
        np.testing.assert_array_equal(getattr(shapes, field.name), getattr(fresh, field.name))
    with pytest.raises(ValueError, match="read-only"):
        shapes.load_share[0] = 0.5  # every simulated block shares them
