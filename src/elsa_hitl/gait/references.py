"""Normative references of the six features (Section 5.3.3) from Moreira et al. (2021).

Features of a gait-cycle-normalised healthy stride (0-100 %, heel strike to heel strike):
f1 = theta(MPA) - theta(HS) [deg]; f2 = PO start - MPA [% of cycle]; f3 = peak plantarflexion
velocity in push-off [deg/%]; f4 = PO end - PO start [%]; f5 = peak plantarflexion moment in
push-off [N m/kg]; f6 = push-off energy, the integral of moment x plantarflexion velocity over
push-off [J/kg]. MPA is the maximal plantarflexion of the loading response (the deepest angle
in the first 15 % of the cycle, where the foot comes flat after heel strike); push-off starts
at the onset of positive ankle power before its late-stance peak and ends when power falls back
to zero or below.

Readers: the published ASCII tree (`Participant<N>/Processed_Data/<V>/<R|L>/<Feature>/T<k>.txt`
with `Metadata.txt`) and the CSV re-export of participant 1 (`healthy.load_moreira_csv_export`).
Conversion to a participant: percent-of-cycle times the participant's own stride time, per-kg
values times the participant's mass, at the nearest reference speed.
"""

from __future__ import annotations

import re
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.gait.features import FEATURES
from elsa_hitl.healthy import GRAVITY, HealthyStrides

SPEED_KEYS = {"V1": 1.0, "V15": 1.5, "V2": 2.0, "V25": 2.5, "V3": 3.0, "V35": 3.5, "V4": 4.0}
NATIVE_UNITS = {"f1": "deg", "f2": "%", "f3": "deg/%", "f4": "%", "f5": "N m/kg", "f6": "J/kg"}
PARTICIPANT_UNITS = {"f1": "deg", "f2": "s", "f3": "deg/s", "f4": "s", "f5": "N m", "f6": "J"}
BUNDLED_REFERENCES = "references_moreira2021_P1.csv"
REFERENCE_COLUMNS = ("feature", "value", "sd", "n", "unit", "speed_kmh", "source")
SOURCE_P1 = "Moreira et al. 2021 (Sci Data 8:103), participant 1"


class ReferenceDataError(ValueError):
    """A malformed reference file; the message names the file and what is wrong."""


def stride_events(
    percent: NDArray[np.float64], angle: NDArray[np.float64], moment: NDArray[np.float64]
) -> dict[str, float]:
    """Events of one normalised stride, in percent of the cycle: mpa, po_start, po_end, toe_off."""
    early = percent <= 15.0
    i_mpa = int(np.argmin(angle[early]))  # deepest plantarflexion of the loading response
    power = moment * -np.gradient(angle, percent)  # N m/kg x deg/% (sign: generation > 0)
    late = (percent >= 30.0) & (percent <= 80.0)
    i_max = int(np.flatnonzero(late)[0] + np.argmax(power[late]))
    if power[i_max] <= 0:
        raise ReferenceDataError("no positive push-off power in late stance")
    i0 = i_max
    while i0 > 0 and power[i0 - 1] > 0:
        i0 -= 1
    i1 = i_max
    while i1 < len(power) - 1 and power[i1 + 1] > 0:
        i1 += 1
    return {
        "mpa": float(percent[i_mpa]),
        "po_start": float(percent[i0]),
        "po_end": float(percent[i1 + 1]) if i1 + 1 < len(percent) else float(percent[i1]),
        "i_mpa": i_mpa,
        "i_po_start": i0,
        "i_po_end": min(i1 + 1, len(percent) - 1),
    }


def stride_features(strides: HealthyStrides) -> pd.DataFrame:
    """f1-f6 in native units (see the module docstring), one row per stride."""
    rows = []
    pct = strides.percent
    for label, ang, mom in zip(
        strides.labels, strides.angle_deg, strides.moment_nm_per_kg, strict=True
    ):
        e = stride_events(pct, ang, mom)
        w = slice(e["i_po_start"], e["i_po_end"] + 1)
        pf_vel = -np.gradient(ang, pct)  # deg/%
        energy = np.trapezoid(mom[w] * np.deg2rad(pf_vel[w]), pct[w])  # J/kg (d% cancels)
        rows.append(
            {
                "stride": label,
                "f1": ang[e["i_mpa"]] - ang[0],
                "f2": e["po_start"] - e["mpa"],
                "f3": float(np.max(pf_vel[w])),
                "f4": e["po_end"] - e["po_start"],
                "f5": float(np.max(mom[w])),
                "f6": float(energy),
            }
        )
    return pd.DataFrame(rows)


def reference_table(per_stride: pd.DataFrame, speed_kmh: float, source: str) -> pd.DataFrame:
    """Mean, sd (ddof=1) and stride count per feature, native units."""
    return pd.DataFrame(
        {
            "feature": list(FEATURES),
            "value": [float(per_stride[f].mean()) for f in FEATURES],
            "sd": [float(per_stride[f].std(ddof=1)) for f in FEATURES],
            "n": [int(per_stride[f].notna().sum()) for f in FEATURES],
            "unit": [NATIVE_UNITS[f] for f in FEATURES],
            "speed_kmh": speed_kmh,
            "source": source,
        }
    )


def bundled_references() -> pd.DataFrame:
    """The bundled default reference table (derived from Moreira P1 at 1 km/h, 6 strides)."""
    ref = resources.files("elsa_hitl") / "resources" / BUNDLED_REFERENCES
    with ref.open("r") as fh:
        return validate_reference_table(pd.read_csv(fh), BUNDLED_REFERENCES)


def validate_reference_table(table: pd.DataFrame, name: str) -> pd.DataFrame:
    """Check a reference table's columns and content; returns it unchanged."""
    missing = [c for c in REFERENCE_COLUMNS if c not in table.columns]
    if missing:
        raise ReferenceDataError(f"{name}: missing column(s) {', '.join(missing)}")
    for speed, group in table.groupby("speed_kmh"):
        have = set(group["feature"])
        if have != set(FEATURES):
            raise ReferenceDataError(
                f"{name}: speed {speed} km/h has features {sorted(have)}, expected f1-f6"
            )
    if table[["value", "sd"]].isna().any().any():
        raise ReferenceDataError(f"{name}: empty value or sd")
    return table


# --------------------------------------------------------------------------- ASCII tree reader


def read_metadata(path: Path) -> dict[str, str]:
    """Metadata.txt: 'Key: value' / 'Key<TAB>value' lines, or a header row and a value row."""
    if not path.is_file():
        raise ReferenceDataError(f"{path}: file missing")
    lines = [
        ln.strip()
        for ln in path.read_text(encoding="utf-8", errors="replace").splitlines()
        if ln.strip()
    ]
    meta: dict[str, str] = {}
    if len(lines) >= 2 and "\t" in lines[0] and ":" not in lines[0]:
        keys, values = lines[0].split("\t"), lines[1].split("\t")
        if len(keys) == len(values):
            meta = {k.strip(): v.strip() for k, v in zip(keys, values, strict=True)}
    if not meta:
        for ln in lines:
            parts = re.split(r"\s*[:\t]\s*", ln, maxsplit=1)
            if len(parts) == 2:
                meta[parts[0].strip()] = parts[1].strip()
    return meta


def body_mass(path: Path) -> float:
    """Body mass [kg] from Metadata.txt (key containing 'Body Mass')."""
    meta = read_metadata(path)
    for key, value in meta.items():
        if "body mass" in key.lower():
            match = re.search(r"[-+]?\d+(?:[.,]\d+)?", value)
            if match is None:
                raise ReferenceDataError(f"{path}: 'Body Mass' is {value!r}, not a number")
            mass = float(match.group().replace(",", "."))
            if not 20.0 < mass < 300.0:
                raise ReferenceDataError(f"{path}: body mass {mass} kg is implausible")
            return mass
    raise ReferenceDataError(f"{path}: no 'Body Mass' entry (found: {sorted(meta)})")


def _read_trial(path: Path, n_expected: int = 1001) -> pd.DataFrame:
    try:
        table = pd.read_csv(path, sep="\t")
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ReferenceDataError(f"{path}: not a tab-separated table ({exc})") from exc
    if len(table) != n_expected:
        raise ReferenceDataError(
            f"{path}: {len(table)} samples, expected {n_expected} (0-100 % in 0.1 % steps)"
        )
    return table


def _ankle_columns(table: pd.DataFrame, path: Path) -> list[str]:
    cols = [c for c in table.columns if re.fullmatch(r"(?i)\s*st\d+_ankle_x\s*", str(c))]
    if not cols:
        raise ReferenceDataError(
            f"{path}: no St<k>_Ankle_X column (columns: {list(table.columns)[:8]} ...)"
        )
    bad = [c for c in cols if not pd.api.types.is_numeric_dtype(table[c]) or table[c].isna().any()]
    if bad:
        raise ReferenceDataError(f"{path}: column(s) {bad} hold empty or non-numeric values")
    return cols


def load_moreira_ascii(root: Path, participant: int) -> dict[float, HealthyStrides]:
    """Strides of one participant of the published ASCII tree, per speed [km/h].

    Reads Angles and Torques_Norm (ankle, sagittal X; the moment is stored plantarflexor
    negative and returned plantarflexion positive) of both sides and every trial, and GRF when
    present; body mass from Metadata.txt.
    """
    base = Path(root) / f"Participant{participant}"
    if not base.is_dir():
        raise ReferenceDataError(f"{base}: folder missing")
    mass = body_mass(base / "Metadata.txt")
    proc = base / "Processed_Data"
    out: dict[float, HealthyStrides] = {}
    speeds = sorted(p for p in proc.iterdir() if p.is_dir()) if proc.is_dir() else []
    if not speeds:
        raise ReferenceDataError(f"{proc}: no speed folders ({', '.join(SPEED_KEYS)})")
    for vdir in speeds:
        if vdir.name not in SPEED_KEYS:
            raise ReferenceDataError(
                f"{vdir}: unknown speed key (expected one of {', '.join(SPEED_KEYS)})"
            )
        angles, moments, grfs, labels = [], [], [], []
        for side in ("R", "L"):
            ang_dir, mom_dir = vdir / side / "Angles", vdir / side / "Torques_Norm"
            if not ang_dir.is_dir():
                continue
            for trial in sorted(ang_dir.glob("T*.txt")):
                mom_path = mom_dir / trial.name
                if not mom_path.is_file():
                    raise ReferenceDataError(f"{mom_path}: file missing (angles exist in {trial})")
                a_tab, m_tab = _read_trial(trial), _read_trial(mom_path)
                a_cols, m_cols = _ankle_columns(a_tab, trial), _ankle_columns(m_tab, mom_path)
                grf_path = vdir / side / "GRF" / trial.name
                g_tab = _read_trial(grf_path) if grf_path.is_file() else None
                for col in a_cols:
                    if col not in m_cols:
                        raise ReferenceDataError(f"{mom_path}: no column {col} matching {trial}")
                    stride = col.split("_")[0]
                    angles.append(a_tab[col].to_numpy(float))
                    moments.append(-m_tab[col].to_numpy(float))
                    gcol = f"{stride}_GRF_Z"
                    if g_tab is not None and gcol in g_tab.columns:
                        grfs.append(g_tab[gcol].to_numpy(float) / (mass * GRAVITY))
                    else:
                        grfs.append(np.full(len(a_tab), np.nan))
                    labels.append(f"{side}/{trial.stem}/{stride}")
        if not angles:
            raise ReferenceDataError(f"{vdir}: no R/Angles or L/Angles trials")
        out[SPEED_KEYS[vdir.name]] = HealthyStrides(
            percent=np.linspace(0.0, 100.0, len(angles[0])),
            angle_deg=np.array(angles),
            moment_nm_per_kg=np.array(moments),
            grf_z_per_bw=np.array(grfs),
            mass_kg=mass,
            labels=tuple(labels),
        )
    return out


def tree_reference_table(root: Path, participants: list[int]) -> pd.DataFrame:
    """Reference table over several participants of the ASCII tree, one block per speed."""
    per_speed: dict[float, list[pd.DataFrame]] = {}
    for p in participants:
        for speed, strides in load_moreira_ascii(root, p).items():
            per_speed.setdefault(speed, []).append(stride_features(strides))
    source = (
        f"Moreira et al. 2021 (Sci Data 8:103), participants {', '.join(map(str, participants))}"
    )
    tables = [
        reference_table(pd.concat(v, ignore_index=True), s, source)
        for s, v in sorted(per_speed.items())
    ]
    return pd.concat(tables, ignore_index=True)


# --------------------------------------------------------------------------- participant units


def participant_references(
    table: pd.DataFrame, stride_s: float, mass_kg: float, speed_kmh: float, far_kmh: float = 0.25
) -> pd.DataFrame:
    """References in the participant's units at the nearest reference speed.

    Percent-of-cycle values times stride_s / 100 [s]; deg/% times 100 / stride_s [deg/s];
    per-kg values times mass_kg. Warns when the nearest speed is more than far_kmh away.
    """
    speeds = np.array(sorted(table["speed_kmh"].unique()), dtype=float)
    nearest = float(speeds[np.argmin(np.abs(speeds - speed_kmh))])
    if abs(nearest - speed_kmh) > far_kmh:
        warnings.warn(
            f"participant walks at {speed_kmh:g} km/h; "
            f"the nearest reference speed is {nearest:g} km/h",
            stacklevel=2,
        )
    ref = (
        table[table["speed_kmh"] == nearest].set_index("feature").loc[list(FEATURES)].reset_index()
    )
    scale = {
        "f1": 1.0,
        "f2": stride_s / 100.0,
        "f3": 100.0 / stride_s,
        "f4": stride_s / 100.0,
        "f5": mass_kg,
        "f6": mass_kg,
    }
    out = pd.DataFrame(
        {
            "feature": ref["feature"],
            "value": [ref["value"][i] * scale[f] for i, f in enumerate(ref["feature"])],
            "sd": [ref["sd"][i] * scale[f] for i, f in enumerate(ref["feature"])],
            "n": ref["n"].astype(int),
            "unit": [PARTICIPANT_UNITS[f] for f in ref["feature"]],
            "speed_kmh": nearest,
            "source": ref["source"],
            "value_native": ref["value"],
            "sd_native": ref["sd"],
            "unit_native": ref["unit"],
            "participant_stride_s": stride_s,
            "participant_mass_kg": mass_kg,
            "participant_speed_kmh": speed_kmh,
        }
    )
    return out
