format: jb-book
root: intro
parts:
  - caption: Data
    chapters:
      - file: executed/01_acquire
