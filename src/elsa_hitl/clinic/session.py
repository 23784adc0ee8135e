"""A recorded session as the clinic sees it: one block's features against the references.

`session_block` reads one block of a participant folder through exactly the path of the
pipeline: the raw data contract (`rawdata.read_raw`, every problem listed in one
`RawDataError`), the feature extraction of the `extract_features` stage
(`gait.extract.extract_participant`), and the participant's references (the pipeline's own,
data/references/references.csv, when the participant is in it). The state of the block is the
mean over its valid cycles of s = f - f_ref (Eq. 5.2).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.gait.extract import ExtractSettings, extract_participant
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.gait.references import bundled_references, participant_references
from elsa_hitl.rawdata import read_raw

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SessionBlock:
    """One block of a recorded session, ready for a recommendation."""

    folder: Path
    participant: str
    block: int
    """The block's number (blocks.csv `block`)."""
    parameters: FloatArray
    """d_plant [N m/(deg/s)], theta_trig [deg], tau_lim [N m] the block walked, (3,)."""
    comfort: float
    """0-10, NaN when not rated."""
    assistance: float
    n_cycles: int
    """Gait cycles detected in the block."""
    n_valid: int
    """Of which valid (the rest carry a reject_reason in the extraction)."""
    features: FloatArray
    """Mean of f1..f6 over the valid cycles, participant units (Table 5.1), (6,); NaN when
    the block has no valid cycle."""
    feature_sd: FloatArray
    """Their standard deviation over the valid cycles, (6,)."""
    references: pd.DataFrame
    """The six references in the participant's units (feature, value, sd, unit, ...)."""
    reference_warnings: tuple[str, ...]
    """Warnings of the reference lookup (e.g. the nearest reference speed is far away)."""

    @property
    def state(self) -> FloatArray:
        """s = f - f_ref of the block mean (6,), participant units (Eq. 5.2)."""
        ref = self.references.set_index("feature").loc[list(FEATURES), "value"]
        return np.asarray(self.features - ref.to_numpy(float), dtype=float)


def session_block(
    folder: Path,
    block: int | None = None,
    settings: ExtractSettings | None = None,
    references: pd.DataFrame | None = None,
    speed_far_kmh: float = 0.25,
    max_nan_run_s: float = 0.5,
) -> SessionBlock:
    """The given block (default: the last one in blocks.csv) of the session in `folder`.

    Reads participant.json and blocks.csv in full and the telemetry of that block only
    (`read_raw(only_blocks=...)`; the extraction's reliability screen compares cycles within
    their block, so the block's cycles are the pipeline's). `references` is a table of
    references in participants' units (data/references/references.csv): its rows for this
    participant are the ones the pipeline used. For a participant not in it, the bundled
    Moreira references are put into the participant's units with the block's own median
    valid stride (the pipeline uses the session's). `max_nan_run_s` is the import's longest
    accepted run of empty samples (params.yaml acquire.max_nan_run_s). Raises
    `rawdata.RawDataError` for a folder the raw data contract rejects (or a block that does
    not exist), ValueError for a block without one valid cycle when references must be
    derived from it.
    """
    which: tuple[int] | Literal["last"] = "last" if block is None else (int(block),)
    raw = read_raw(Path(folder), max_nan_run_s=max_nan_run_s, only_blocks=which)
    number = int(raw.blocks["block"].iloc[0])
    cycles = extract_participant(raw, settings or ExtractSettings(), progress=False)
    valid = cycles[cycles["valid"]]
    pid = raw.participant.id
    caught: list[str] = []
    if references is not None and pid in set(references["participant"]):
        ref = references[references["participant"] == pid].reset_index(drop=True)
    else:
        if valid.empty:
            raise ValueError(
                f"{raw.folder}, block {number}: no valid gait cycle, so no stride time to put "
                "the references into the participant's units"
            )
        with warnings.catch_warnings(record=True) as found:
            warnings.simplefilter("always")
            ref = participant_references(
                bundled_references(),
                float(valid["stride_s"].median()),
                raw.participant.mass_kg,
                raw.participant.speed_kmh,
                speed_far_kmh,
            )
        caught = [str(w.message) for w in found]
    b = raw.blocks.iloc[0]
    ok = valid[list(FEATURES)].to_numpy(float)
    nan6 = np.full(len(FEATURES), np.nan)
    rating = {k: float(b[k]) if pd.notna(b[k]) else np.nan for k in ("comfort", "assistance")}
    return SessionBlock(
        folder=raw.folder,
        participant=pid,
        block=number,
        parameters=b[list(TUNED_PARAMETERS)].to_numpy(float),
        comfort=rating["comfort"],
        assistance=rating["assistance"],
        n_cycles=len(cycles),
        n_valid=len(valid),
        features=ok.mean(axis=0) if len(ok) else nan6,
        feature_sd=ok.std(axis=0, ddof=1) if len(ok) > 1 else nan6,
        references=ref,
        reference_warnings=tuple(caught),
    )
