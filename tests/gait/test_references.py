"""Normative references: loaders, features on real strides, conversion, malformed files."""

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.gait.features import FEATURES
from elsa_hitl.gait.references import (
    SOURCE_P1,
    ReferenceDataError,
    bundled_references,
    load_moreira_ascii,
    participant_references,
    reference_table,
    stride_events,
    stride_features,
    tree_reference_table,
)
from elsa_hitl.healthy import bundled_healthy_curves, load_moreira_csv_export
from tests.conftest import shared_path

# ../shared/data/README.md: mean +- sd (population sd) over the six strides
README = {
    "f1": (-4.5, 0.7),
    "f2": (43.6, 3.5),
    "f3": (4.14, 0.43),
    "f4": (12.7, 2.5),
    "f5": (1.39, 0.06),
    "f6": (0.29, 0.05),
}


@pytest.fixture(scope="module")
def strides():
    return load_moreira_csv_export(shared_path("moreira2021_P1_1kmh"))


def test_features_of_real_strides_match_the_documented_values(strides):
    per = stride_features(strides)
    for f, (mean, sd) in README.items():
        assert per[f].mean() == pytest.approx(mean, abs=max(0.02 * abs(mean), 0.01))
        assert per[f].std(ddof=0) == pytest.approx(sd, abs=max(0.15 * sd, 0.01))


def test_events_fall_where_gait_literature_puts_them(strides):
    for ang, mom, grf in zip(
        strides.angle_deg, strides.moment_nm_per_kg, strides.grf_z_per_bw, strict=True
    ):
        e = stride_events(strides.percent, ang, mom)
        toe = strides.percent[(strides.percent > 30) & (grf < 0.02)][0]
        assert 1.0 <= e["mpa"] <= 10.0  # maximal plantarflexion a few percent after heel strike
        assert 35.0 <= e["po_start"] <= 55.0  # push-off in mid-to-late stance
        assert 58.0 <= toe <= 67.0 and e["po_start"] < e["po_end"] <= toe + 3.0


def test_bundled_table_recomputes_from_shared_data(strides):
    again = reference_table(stride_features(strides), 1.0, SOURCE_P1)
    pd.testing.assert_frame_equal(again, bundled_references(), check_exact=False, rtol=1e-9)


def _write_tree(root, curves, mass=66.2, speeds=("V1",), strides=2):
    p = root / "Participant1"
    (p / "Processed_Data").mkdir(parents=True)
    (p / "Metadata.txt").write_text(f"Gender: M\nAge: 24\nBody Height: 1.75\nBody Mass: {mass}\n")
    pct = np.linspace(0, 100, 1001)
    ang = np.interp(pct, curves["percent"], curves["angle_deg_mean"])
    mom = np.interp(pct, curves["percent"], curves["moment_nm_per_kg_mean"])
    for v in speeds:
        for side in ("R", "L"):
            for feat, data in (("Angles", ang), ("Torques_Norm", -mom)):
                d = p / "Processed_Data" / v / side / feat
                d.mkdir(parents=True)
                cols = {}
                for k in range(1, strides + 1):
                    for axis, scale in (("X", 1.0), ("Y", 0.1), ("Z", 0.2)):
                        cols[f"St{k}_Ankle_{axis}"] = data * scale
                        cols[f"St{k}_Knee_{axis}"] = data * 0.5
                pd.DataFrame(cols).to_csv(d / "T1.txt", sep="\t", index=False)
    return p


def test_ascii_tree_loader_reads_the_published_layout(tmp_path):
    curves = bundled_healthy_curves()
    _write_tree(tmp_path, curves, speeds=("V1", "V25"))
    data = load_moreira_ascii(tmp_path, 1)
    assert sorted(data) == [1.0, 2.5]
    s = data[1.0]
    assert s.mass_kg == 66.2 and len(s.labels) == 4  # two sides x two strides
    assert s.moment_nm_per_kg.max() > 1.0  # sign flipped to plantarflexion positive
    table = tree_reference_table(tmp_path, [1])
    assert set(table["speed_kmh"]) == {1.0, 2.5} and len(table) == 12
    assert (table.groupby("speed_kmh")["n"].min() == 4).all()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda p: (p / "Metadata.txt").write_text("Gender: M\nAge: 24\n"), "no 'Body Mass' entry"),
        (
            lambda p: (p / "Metadata.txt").write_text("Body Mass: heavy\n"),
            "'Body Mass' is 'heavy', not a number",
        ),
        (lambda p: (p / "Metadata.txt").unlink(), "Metadata.txt: file missing"),
        (
            lambda p: (
                pd.read_csv(f := p / "Processed_Data/V1/R/Angles/T1.txt", sep="\t")
                .iloc[:900]
                .to_csv(f, sep="\t", index=False)
            ),
            "900 samples, expected 1001",
        ),
        (
            lambda p: (
                pd.read_csv(f := p / "Processed_Data/V1/R/Angles/T1.txt", sep="\t")
                .filter(like="Knee")
                .to_csv(f, sep="\t", index=False)
            ),
            "no St<k>_Ankle_X column",
        ),
        (
            lambda p: (p / "Processed_Data/V1/R/Torques_Norm/T1.txt").unlink(),
            "Torques_Norm/T1.txt: file missing",
        ),
        (
            lambda p: (p / "Processed_Data/V1").rename(p / "Processed_Data/V9"),
            "V9: unknown speed key",
        ),
    ],
)
def test_malformed_reference_files_get_clear_errors(tmp_path, damage, message):
    p = _write_tree(tmp_path, bundled_healthy_curves())
    damage(p)
    with pytest.raises(ReferenceDataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_moreira_ascii(tmp_path, 1)


def test_conversion_to_participant_units_known_answer():
    native = pd.DataFrame(
        {
            "feature": list(FEATURES),
            "value": [-4.5, 43.6, 4.14, 12.7, 1.39, 0.29],
            "sd": [0.7, 3.5, 0.43, 2.5, 0.06, 0.05],
            "n": 6,
            "unit": ["deg", "%", "deg/%", "%", "N m/kg", "J/kg"],
            "speed_kmh": 1.0,
            "source": "test",
        }
    )
    ref = participant_references(native, stride_s=2.0, mass_kg=100.0, speed_kmh=1.0).set_index(
        "feature"
    )
    assert ref.loc["f1", "value"] == -4.5
    assert ref.loc["f2", "value"] == pytest.approx(0.872) and ref.loc["f4", "sd"] == pytest.approx(
        0.05
    )
    assert ref.loc["f3", "value"] == pytest.approx(207.0)
    assert ref.loc["f5", "value"] == pytest.approx(139.0) and ref.loc[
        "f6", "value"
    ] == pytest.approx(29.0)
    faster = pd.concat([native, native.assign(speed_kmh=2.0, value=native["value"] * 2)])
    with pytest.warns(UserWarning, match="nearest reference speed is 2 km/h"):
        far = participant_references(faster, 2.0, 100.0, speed_kmh=3.0)
    assert far["speed_kmh"].iloc[0] == 2.0 and far.set_index("feature").loc["f1", "value"] == -9.0
