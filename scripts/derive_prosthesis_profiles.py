"""Re-derive the bundled prosthesis torque profiles (Quesada 2016) and Falisse walking curves.

Usage: python scripts/derive_prosthesis_profiles.py [path/to/ExperimentalData.mat]
Writes src/elsa_hitl/resources/ankle_torque_quesada2016_falisse.csv.
"""

import sys
from pathlib import Path

from elsa_hitl.healthy import BUNDLED_PROSTHESIS, derive_prosthesis_profiles

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    default = ROOT.parent / "shared/data/falisse_3dpredictsim/ExperimentalData.mat"
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    table = derive_prosthesis_profiles(src)
    out = ROOT / "src/elsa_hitl/resources" / BUNDLED_PROSTHESIS
    table.to_csv(out, index=False, lineterminator="\n")
    print(f"{len(table)} rows -> {out}")
