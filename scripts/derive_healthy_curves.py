"""Re-derive the bundled healthy curves from ../shared/data (Moreira et al. 2021, P1, 1 km/h).

Usage: python scripts/derive_healthy_curves.py [path/to/moreira2021_P1_1kmh]
Writes src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv.
"""

import sys
from pathlib import Path

from elsa_hitl.healthy import BUNDLED_CURVES, derive_healthy_curves, load_moreira_csv_export

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    src = (
        Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared/data/moreira2021_P1_1kmh"
    )
    strides = load_moreira_csv_export(src)
    table = derive_healthy_curves(strides)
    out = ROOT / "src/elsa_hitl/resources" / BUNDLED_CURVES
    table.to_csv(out, index=False, lineterminator="\n")
    print(f"{len(strides.labels)} strides, body mass {strides.mass_kg:.2f} kg -> {out}")
