"""The raw data contract (design.md, 'Data contracts'): reading, validating and writing.

One folder per participant::

    participant.json   id, mass_kg, side, speed_kmh, notes
    blocks.csv         block, d_plant, theta_trig, tau_lim, comfort, assistance
    block_NNN.csv      t_s, ankle_angle_deg, ankle_torque_nm, fsm_state[, ankle_velocity_dps]
    truth/             virtual participant only (ground truth; never read by learning stages)

Every problem is reported with the file, the line (the physical 1-based line in the file:
blank lines and `#` comment lines are skipped but still counted) or column, and what is wrong;
all problems found are listed in one `RawDataError`. Files are UTF-8 (a byte-order mark is
accepted), comma separated, with LF or CRLF line ends. Beyond the format, import checks the
plausibility of the units (angle in degrees, time in seconds, plantarflexion moment positive)
and says which unit was probably meant. Short runs of empty
samples (telemetry dropouts) are allowed up to `max_nan_run_s`; they are kept and left for
the feature stage to reject, never filled or dropped here.

The modules, in the order a file goes through them:

* `contract`: the column and file names, `ParticipantInfo`, `RawSession`, `RawDataError`;
* `csvfiles`: the physical files (encoding, separator, comment lines and line numbers,
  header, cells that are not numbers);
* `validate`: the values (block numbering, Table 5.2 bounds, ratings, time, sample rate,
  dropouts, state codes, unit plausibility);
* `read`: `read_raw`, a folder to a validated `RawSession`;
* `write`: `write_raw`, `canonical_copy` and `derive_velocity`.

Import from `elsa_hitl.rawdata` itself; the names below are its interface.
"""

from elsa_hitl.rawdata.contract import (
    BLOCK_COLUMNS,
    BLOCK_FILE,
    MAX_REPORTED,
    PARTICIPANT_ID,
    RATING_COLUMNS,
    SIGNAL_COLUMNS,
    TELEMETRY_REQUIRED,
    VELOCITY,
    ParticipantInfo,
    RawDataError,
    RawSession,
    block_file_name,
)
from elsa_hitl.rawdata.csvfiles import CsvText, LineMap, scan_csv
from elsa_hitl.rawdata.read import read_participant, read_raw
from elsa_hitl.rawdata.validate import (
    MAX_BLOCK_DURATION_S,
    MAX_SAMPLE_INTERVAL_S,
    MIN_ANGLE_RANGE_DEG,
    MIN_PUSH_OFF_TORQUE_NM,
    validate_blocks,
    validate_telemetry,
)
from elsa_hitl.rawdata.write import canonical_copy, derive_velocity, write_raw

__all__ = [
    "BLOCK_COLUMNS",
    "BLOCK_FILE",
    "MAX_BLOCK_DURATION_S",
    "MAX_REPORTED",
    "MAX_SAMPLE_INTERVAL_S",
    "MIN_ANGLE_RANGE_DEG",
    "MIN_PUSH_OFF_TORQUE_NM",
    "PARTICIPANT_ID",
    "RATING_COLUMNS",
    "SIGNAL_COLUMNS",
    "TELEMETRY_REQUIRED",
    "VELOCITY",
    "CsvText",
    "LineMap",
    "ParticipantInfo",
    "RawDataError",
    "RawSession",
    "block_file_name",
    "canonical_copy",
    "derive_velocity",
    "read_participant",
    "read_raw",
    "scan_csv",
    "validate_blocks",
    "validate_telemetry",
    "write_raw",
]
