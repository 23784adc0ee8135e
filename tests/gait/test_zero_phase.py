"""The compiled zero-phase filter equals scipy.signal.sosfiltfilt to the last bit."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import butter, sosfilt_zi, sosfiltfilt

from elsa_hitl.gait.zero_phase import filtfilt_rows


def _edge(sos: np.ndarray) -> int:
    """sosfiltfilt's default padding: 3 x the taps (fewer for first-order sections)."""
    ntaps = 2 * sos.shape[0] + 1
    ntaps -= min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * ntaps


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 8])
def test_equals_scipy_bit_for_bit(order: int) -> None:
    rng = np.random.default_rng(order)
    for fs in (100.0, 500.0, 1000.0):
        sos = butter(order, float(rng.uniform(1.0, fs / 2.5)), btype="low", fs=fs, output="sos")
        edge = _edge(sos)
        k, n = int(rng.integers(1, 5)), int(rng.integers(edge + 1, 5000))
        # a random walk with an offset and a trend: the edges' reflection matters
        x = 40.0 * np.cumsum(rng.normal(size=(k, n)), axis=1) + rng.normal(size=(k, 1)) * 1e3
        out = filtfilt_rows(sos, sosfilt_zi(sos), x, edge)
        np.testing.assert_array_equal(out, sosfiltfilt(sos, x, axis=-1))


def test_rows_are_filtered_as_alone() -> None:
    sos = butter(4, 12.0, btype="low", fs=500.0, output="sos")
    zi = sosfilt_zi(sos)
    x = np.cumsum(np.random.default_rng(1).normal(size=(3, 3000)), axis=1)
    edge = _edge(sos)
    together = filtfilt_rows(sos, zi, x, edge)
    for i in range(3):
        np.testing.assert_array_equal(together[i], filtfilt_rows(sos, zi, x[i : i + 1], edge)[0])


def test_shortest_signal_and_too_short() -> None:
    sos = butter(4, 20.0, btype="low", fs=500.0, output="sos")
    edge = _edge(sos)
    assert edge == 15  # two sections, 5 taps
    x = np.sin(np.arange(edge + 1, dtype=float))[None, :]
    np.testing.assert_array_equal(
        filtfilt_rows(sos, sosfilt_zi(sos), x, edge), sosfiltfilt(sos, x, axis=-1)
    )
    with pytest.raises(ValueError, match="n > 15"):
        filtfilt_rows(sos, sosfilt_zi(sos), x[:, :edge], edge)


@pytest.mark.parametrize("compiled", [True, False])
def test_both_backends_of_lowpass_equal_scipy(
    monkeypatch: pytest.MonkeyPatch, compiled: bool
) -> None:
    from elsa_hitl.gait import events

    monkeypatch.setattr(events, "_compiled_filter", lambda: compiled)
    rng = np.random.default_rng(7)
    x = np.cumsum(rng.normal(size=(4, 3000)), axis=1)
    x[:, 1200:1210] = np.nan  # two runs, filtered separately
    cutoffs = [12.0, 20.0, 20.0, 5.0]
    for order in (3, 4):
        out = events.lowpass_rows(x, 500.0, cutoffs, order)
        for k, cut in enumerate(cutoffs):
            sos = butter(order, cut, btype="low", fs=500.0, output="sos")
            for a, b in ((0, 1200), (1210, 3000)):
                np.testing.assert_array_equal(out[k, a:b], sosfiltfilt(sos, x[k, a:b]))
            assert np.isnan(out[k, 1200:1210]).all()


def test_extraction_alone_does_not_load_numba() -> None:
    """A command that reads and extracts one block (the clinic's) filters with scipy and
    never imports numba: its start-up stays without numba's ~0.4 s."""
    code = (
        "import sys, numpy as np\n"
        "from elsa_hitl.gait.events import lowpass_rows\n"
        "x = np.cumsum(np.random.default_rng(0).normal(size=(2, 2000)), axis=1)\n"
        "lowpass_rows(x, 500.0, [12.0, 20.0], 4)\n"
        "print('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
