stages:
  acquire:
    cmd: >-
      mkdir -p book/executed &&
      papermill --log-level WARNING notebooks/01_acquire.ipynb book/executed/01_acquire.ipynb
      -p source "${acquire.source}"
      -p participant_id "${acquire.participant_id}"
      -p seed ${acquire.seed}
      -p n_blocks ${acquire.n_blocks}
      -p cycles_per_block ${acquire.cycles_per_block}
      -p rated_cycles ${acquire.rated_cycles}
      -p mass_kg ${acquire.mass_kg}
      -p speed_kmh ${acquire.speed_kmh}
      -p side "${acquire.side}"
      -p sample_rate_hz ${acquire.sample_rate_hz}
      -p corruption_scale ${acquire.corruption_scale}
      -p max_nan_run_s ${acquire.max_nan_run_s} &&
      python -m elsa_hitl.nbclean book/executed/01_acquire.ipynb
    deps:
      - notebooks/01_acquire.ipynb
      - src/elsa_hitl/acquire.py
      - src/elsa_hitl/ankle_model.py
      - src/elsa_hitl/device.py
      - src/elsa_hitl/healthy.py
      - src/elsa_hitl/protocol.py
      - src/elsa_hitl/ratings.py
      - src/elsa_hitl/rawdata.py
      - src/elsa_hitl/segmentation.py
      - src/elsa_hitl/virtual_checks.py
      - src/elsa_hitl/virtual_participant.py
      - src/elsa_hitl/figures/acquire.py
      - src/elsa_hitl/figures/style.py
      - src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv
    params:
      - acquire
    outs:
      - data/raw
      - book/executed/01_acquire.ipynb

  book:
    cmd: >-
      jupyter-book build book --warningiserror --keep-going --quiet
    deps:
      - book/_config.yml
      - book/_toc.yml
      - book/intro.md
      - book/executed/01_acquire.ipynb
    outs:
      - book/_build/html
