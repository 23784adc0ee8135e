"""The DAG's stages: one module per stage of dvc.yaml, each with one `run_<stage>` that holds
all of that stage's file I/O.

A stage's notebook passes its `parameters` cell (which mirrors the stage's section of
params.yaml) to its `run_<stage>`, then narrates and draws what it returns; nothing else in
the project reads or writes a stage's files. Every function takes `root` (default: the project
the user runs in, `paths.project_root()`), writes only below its own declared outputs, and can
be called without papermill (tests do). One module per stage keeps each stage's DVC
dependencies to the library code it actually runs (tests/test_dvc_yaml.py checks them).

| stage             | reads                          | writes                                  |
|-------------------|--------------------------------|-----------------------------------------|
| acquire           | a lab folder, or nothing       | data/raw/<participant>/                 |
| extract_features  | data/raw                       | data/features/                          |
| build_references  | data/raw, data/features        | data/references/                        |
| build_transitions | data/features, data/references | data/transitions/                       |
| train             | data/transitions               | data/models/baseline/, small_dataset/   |
| validate          | data/models/baseline           | data/metrics/baseline*, data/validation |
| ablate            | models/baseline, validation    | data/models/ablations/<axis>/, metrics  |
| retain            | models/baseline, metrics       | data/models/retained/, metrics          |
| report            | metrics and models             | data/metrics/reproduction_report.csv    |
"""
