import numpy as np
import pytest

from elsa_hitl.gait.features import cycle_features


def test_features_equal_hand_computed_values_on_analytic_cycle():
    """theta = 10 cos(2 pi t / 1.6) deg, constant 50 N m push-off torque over [0.9, 1.2] s."""
    fs = 1000.0
    t = np.arange(0, 1.6, 1 / fs)
    w = 2 * np.pi / 1.6
    angle = 10 * np.cos(w * t) - 5 * np.exp(-(((t - 0.1) / 0.03) ** 2))
    velocity = -10 * w * np.sin(w * t) + 5 * 2 * (t - 0.1) / 0.03**2 * np.exp(
        -(((t - 0.1) / 0.03) ** 2)
    )
    torque = np.where((t >= 0.9) & (t <= 1.2), 50.0, 5.0)
    hs, mpa, po0, po1 = 0, 100, 900, 1200
    f = cycle_features(t, angle, velocity, torque, hs, mpa, po0, po1)
    assert f["f1"] == pytest.approx(angle[100] - angle[0])
    assert f["f2"] == pytest.approx(0.8)
    assert f["f4"] == pytest.approx(0.3)
    assert f["f5"] == pytest.approx(50.0)
    # plantarflexion velocity -d(theta)/dt peaks where sin(w t) = 1, t = 0.4 s: outside the
    # window; inside [0.9, 1.2] the largest value is at 0.9 s
    assert f["f3"] == pytest.approx(-velocity[900], rel=1e-9)
    # energy = tau * (theta(0.9) - theta(1.2)) in rad for a constant torque
    assert f["f6"] == pytest.approx(50.0 * np.deg2rad(angle[900] - angle[1200]), rel=1e-5)
