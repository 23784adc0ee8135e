"""The `elsa-hitl` command for a lab: check a recorded session, recommend the next block's
parameters, print a session card.

    elsa-hitl check FOLDER
    elsa-hitl add FOLDER
    elsa-hitl recommend FOLDER [--model DIR] [--block N] [--json]
    elsa-hitl card FOLDER -o card.html

The commands run inside an elsa-hitl project (the folder holding dvc.yaml, or
ELSA_HITL_ROOT): the model, its bootstrap ensemble, the training transitions and the
participant's references come from there: the participant's own (data/participants/<id>/, the
`participant@<id>` stage, once `add` has listed the folder and `dvc repro` has run), else the
deployed model (data/models/default_opi, its ensemble data/clinic/, data/transitions and
data/references/references.csv; a participant not in it gets the bundled references in its
units). So do the
settings of feature extraction and of the reference lookup (params.yaml `acquire`,
`extract_features`, `build_references`, `build_transitions`, `clinic`), so that a session's
state is the one the pipeline would compute. A problem with the data exits with status 1 and
the list of problems (no traceback); a wrong option exits with status 2.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any, NoReturn

import click
import pandas as pd
import yaml

from elsa_hitl.clinic import (
    AdviceSettings,
    Coverage,
    Ensemble,
    advise,
    append_record,
    audit_record,
    model_hash,
    session_block,
    session_hash,
)
from elsa_hitl.clinic.advice import Advice
from elsa_hitl.clinic.session import SessionBlock
from elsa_hitl.gait.extract import ExtractSettings, extract_settings
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.paths import project_root
from elsa_hitl.rawdata import RawDataError, read_raw

DEFAULT_MODEL = Path("data/models/default_opi")
"""The deployed model, relative to the project root (the default OPI of the book)."""
CLINIC = Path("data/clinic")
"""The `clinic` stage's output: the deployed model's bootstrap ensemble."""
TRANSITIONS = Path("data/transitions")
REFERENCES = Path("data/references/references.csv")
"""The pipeline's references in each participant's units (the `build_references` stage)."""
PARTICIPANTS = Path("data/participants")
"""One folder per listed participant (stage `participant@<id>`): model/, ensemble/,
transitions/, references.csv."""
PARTICIPANT_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")
"""A participant id usable as a DVC stage key (participant@<id>) and a file name."""


def _fail(message: str) -> NoReturn:
    click.echo(message, err=True)
    sys.exit(1)


def _root() -> Path | None:
    try:
        return project_root()
    except FileNotFoundError:
        return None


def _params(root: Path | None) -> dict[str, Any]:
    path = None if root is None else root / "params.yaml"
    if path is None or not path.is_file():
        return {}
    loaded = yaml.safe_load(path.read_text())
    return loaded if isinstance(loaded, dict) else {}


def _settings(params: dict[str, Any]) -> tuple[ExtractSettings, float, float, AdviceSettings]:
    section = params.get("extract_features")
    extract = extract_settings(**section) if section else ExtractSettings()
    max_nan = float(params.get("acquire", {}).get("max_nan_run_s", 0.5))
    far = float(params.get("build_references", {}).get("speed_far_kmh", 0.25))
    default = AdviceSettings()
    clinic = params.get("clinic", {})
    advice = AdviceSettings(
        level=float(clinic.get("level", default.level)),
        support_distance=float(clinic.get("support_distance", default.support_distance)),
        min_valid_cycles=int(
            params.get("build_transitions", {}).get(
                "min_cycles_per_block", default.min_valid_cycles
            )
        ),
    )
    return extract, max_nan, far, advice


def _references(path: Path | None) -> pd.DataFrame | None:
    return pd.read_csv(path) if path is not None and path.is_file() else None


def _own(root: Path | None, folder: Path) -> Path | None:
    """data/participants/<id>/ when the folder's participant has its own trained model there
    (None otherwise, or when participant.json cannot be read: the contract reports that)."""
    try:
        pid = json.loads((folder / "participant.json").read_text())["id"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    own = None if root is None else root / PARTICIPANTS / str(pid)
    return own if own is not None and (own / "model" / "model.json").is_file() else None


def _in_project(root: Path | None, path: Path | None, default: Path, what: str) -> Path:
    if path is not None:
        return path
    if root is None:
        _fail(f"no elsa-hitl project here (no dvc.yaml above {Path.cwd()}): pass --{what}")
    return root / default


def _recommendation(
    folder: Path,
    block: int | None,
    model_dir: Path | None,
    clinic_dir: Path | None,
    transitions: Path | None,
) -> tuple[SessionBlock, Advice, dict[str, Any]]:
    root = _root()
    extract, max_nan, far, advice_settings = _settings(_params(root))
    explicit = (model_dir, clinic_dir, transitions) != (None, None, None)
    own = None if explicit else _own(root, folder)
    if own is not None:  # the participant's own model, ensemble, data and references
        model_dir, clinic_dir, transitions = own / "model", own / "ensemble", own / "transitions"
        references: Path | None = own / "references.csv"
    else:
        model_dir = _in_project(root, model_dir, DEFAULT_MODEL, "model")
        clinic_dir = _in_project(root, clinic_dir, CLINIC, "ensemble")
        transitions = _in_project(root, transitions, TRANSITIONS, "transitions")
        references = None if root is None else root / REFERENCES
    if not (model_dir / "model.json").is_file():
        _fail(f"--model {model_dir}: no model.json there (run `dvc repro` first)")
    if not transitions.is_dir():
        _fail(f"--transitions {transitions}: not a folder (run `dvc repro` first)")
    try:
        session = session_block(
            folder,
            block,
            extract,
            _references(references),
            speed_far_kmh=far,
            max_nan_run_s=max_nan,
        )
    except ValueError as exc:  # RawDataError is one: the contract's list of problems
        _fail(str(exc))
    model = OPIModel.load(model_dir)
    identity: dict[str, Any] = {"model": str(model_dir), "model_sha256": model_hash(model_dir)}
    ensemble = None
    if (clinic_dir / "ensemble.json").is_file():
        candidate = Ensemble.load(clinic_dir)
        if candidate.model_hash == identity["model_sha256"]:
            ensemble = candidate
    identity["ensemble"] = str(clinic_dir) if ensemble else None
    coverage = Coverage.of(load_transition_set(transitions), model.normalisers.action_scale)
    try:
        advice = advise(session, model, coverage, ensemble, advice_settings)
    except ValueError as exc:
        _fail(str(exc))
    identity["inputs_sha256"] = session_hash(session.folder)
    return session, advice, identity


def _log(
    log: Path | None, no_log: bool, folder: Path, advice: Advice, identity: dict[str, Any]
) -> Path | None:
    if no_log:
        return None
    if log is None:
        root = _root()
        base = root / "logs" if root is not None else Path(folder).resolve().parent
        log = base / f"{advice.participant}.recommendations.jsonl"
    record = audit_record(
        advice,
        inputs=identity["inputs_sha256"],
        model=identity["model_sha256"],
        ensemble=identity["model_sha256"] if identity["ensemble"] else None,
    )
    append_record(log, record)
    return log


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="elsa-hitl")
def main() -> None:
    """elsa-hitl: offline human-in-the-loop tuning of the ELSA ankle prosthesis.

    Check a participant folder against the raw data contract, recommend the parameters of the
    next block from a recorded session, or print a session card. Run inside an elsa-hitl
    project after `dvc repro` (see README.md)."""


@main.command()
@click.argument("folder", type=click.Path(path_type=Path))
def check(folder: Path) -> None:
    """Validate FOLDER against the raw data contract (participant.json, blocks.csv,
    block_NNN.csv). Exit 0 when valid; exit 1 with every problem (file, line, column, what is
    wrong) otherwise."""
    _, max_nan, _, _ = _settings(_params(_root()))
    try:
        raw = read_raw(folder, max_nan_run_s=max_nan)
    except RawDataError as exc:
        _fail(f"{exc}\n{len(exc.problems)} problem(s)")
    n = len(raw.blocks)
    click.echo(f"{folder}: valid ({raw.participant.id}, {n} blocks)")


@main.command()
@click.argument("folder", type=click.Path(path_type=Path))
def add(folder: Path) -> None:
    """List FOLDER, a participant in the raw data contract, in the project's params.yaml
    (section `participants`, keyed by participant.json's id), so that the next `dvc repro` runs
    stage participant@<id>: the participant's own model, validation, recommendation and book
    page. Refuses a folder that `check` rejects and an id already listed with another folder.
    A folder inside the project is written relative to it, any other as an absolute path."""
    from ruamel.yaml import YAML

    root = _root()
    if root is None:
        _fail(f"no elsa-hitl project here (no dvc.yaml above {Path.cwd()})")
    _, max_nan, _, _ = _settings(_params(root))
    try:
        raw = read_raw(folder, max_nan_run_s=max_nan)
    except RawDataError as exc:
        _fail(f"{exc}\n{len(exc.problems)} problem(s); not added")
    pid = raw.participant.id
    if not PARTICIPANT_ID.fullmatch(pid):
        _fail(
            f"{folder / 'participant.json'}: id {pid!r} must be letters, digits, '_' or '-' "
            "(it names the participant's stage and files); not added"
        )
    where = Path(folder).resolve()
    entry = str(where.relative_to(root)) if where.is_relative_to(root) else str(where)
    yaml_rt = YAML()  # round trip: the file's comments and order stay as they are
    yaml_rt.width = 4096
    yaml_rt.preserve_quotes = True
    path = root / "params.yaml"
    if not path.is_file():
        _fail(f"{path}: missing; the project's params.yaml lists its participants")
    params = yaml_rt.load(path.read_text(encoding="utf-8"))
    listed = params.get("participants")
    if listed is None:
        params["participants"] = listed = {}
    if pid in listed:
        if (root / str(listed[pid])).resolve() == where:
            click.echo(f"{pid} is already listed in {path} ({listed[pid]})")
            return
        _fail(
            f"{path}: participants.{pid} already lists {listed[pid]}, not {entry}; remove that "
            "entry first (a participant id names one folder)"
        )
    listed[pid] = entry
    with path.open("w", encoding="utf-8") as out:
        yaml_rt.dump(params, out)
    click.echo(
        f"added {pid}: {entry} to {path} (participants); run `dvc repro` to train its model and "
        "build its page"
    )


_SESSION_OPTIONS = [
    click.option(
        "--block", type=int, default=None, help="Block to recommend from (default: the last)."
    ),
    click.option(
        "--model",
        "model_dir",
        type=click.Path(path_type=Path),
        default=None,
        help=f"Saved model folder (default: <project>/{DEFAULT_MODEL}).",
    ),
    click.option(
        "--ensemble",
        "clinic_dir",
        type=click.Path(path_type=Path),
        default=None,
        help=f"The model's bootstrap ensemble (default: <project>/{CLINIC}); without a "
        "matching one there is no interval.",
    ),
    click.option(
        "--transitions",
        type=click.Path(path_type=Path),
        default=None,
        help=f"The model's training transitions (default: <project>/{TRANSITIONS}).",
    ),
    click.option(
        "--log",
        type=click.Path(path_type=Path),
        default=None,
        help="Audit trail to append to "
        "(default: <project>/logs/<participant>.recommendations.jsonl).",
    ),
    click.option("--no-log", is_flag=True, help="Do not append to the audit trail."),
]


def _session_options(fn: Any) -> Any:
    for option in reversed(_SESSION_OPTIONS):
        fn = option(fn)
    return fn


@main.command()
@click.argument("folder", type=click.Path(path_type=Path))
@_session_options
@click.option("--json", "as_json", is_flag=True, help="Print the machine record (JSON).")
def recommend(
    folder: Path,
    block: int | None,
    model_dir: Path | None,
    clinic_dir: Path | None,
    transitions: Path | None,
    log: Path | None,
    no_log: bool,
    as_json: bool,
) -> None:
    """Recommend the parameters of the next block after the last (or --block) block of
    FOLDER: physical units, a 90 % interval per parameter (the model's bootstrap ensemble),
    the predicted change of each feature, and warnings (state outside the training data,
    step off the data's support, few valid cycles, unrated block)."""
    _, advice, identity = _recommendation(folder, block, model_dir, clinic_dir, transitions)
    written = _log(log, no_log, folder, advice, identity)
    if as_json:
        record = advice.record() | {"identity": identity, "log": str(written) if written else None}
        click.echo(json.dumps(record, indent=1, sort_keys=True))
    else:
        click.echo(advice.summary())
        if written is not None:
            click.echo(f"  logged to {written}")


@main.command()
@click.argument("folder", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", type=click.Path(path_type=Path), required=True, help="HTML file to write."
)
@_session_options
def card(
    folder: Path,
    output: Path,
    block: int | None,
    model_dir: Path | None,
    clinic_dir: Path | None,
    transitions: Path | None,
    log: Path | None,
    no_log: bool,
) -> None:
    """Write a one-page session card (self-contained HTML, opens offline): participant and
    block, the six features against the healthy band, the recommendation with its interval
    and warnings, model and data identity. The recommendation is logged as by `recommend`."""
    from elsa_hitl.clinic.audit import package_version
    from elsa_hitl.figures.clinic import session_card

    session, advice, identity = _recommendation(folder, block, model_dir, clinic_dir, transitions)
    _log(log, no_log, folder, advice, identity)
    page = session_card(session, advice, identity | {"package_version": package_version()})
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(page, encoding="utf-8")
    click.echo(f"wrote {output}")


if __name__ == "__main__":
    main()
