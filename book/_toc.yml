format: jb-book
root: intro
parts:
  - caption: Data
    chapters:
      - file: executed/01_acquire
  - caption: State
    chapters:
      - file: executed/02_extract_features
      - file: executed/03_build_references
  - caption: Learning
    chapters:
      - file: executed/04_build_transitions
      - file: executed/05_train
      - file: executed/06_validate
