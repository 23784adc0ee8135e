format: jb-book
root: intro
parts:
  - caption: Framework
    chapters:
      - file: framework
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
  - caption: Ablations
    chapters:
      - file: executed/07_ablation_feature_weights
        title: "Ablation: Feature weights W"
      - file: executed/07_ablation_R_a_per_dim_scale
        title: "Ablation: Action-cost rescaling R_a"
      - file: executed/07_ablation_gamma
        title: "Ablation: Discount factor gamma"
      - file: executed/07_ablation_lambda_reg
        title: "Ablation: Tikhonov regularisation lambda_reg"
      - file: executed/07_ablation_lambda_h
        title: "Ablation: Human/prosthesis balance lambda_h"
      - file: executed/07_ablation_alpha
        title: "Ablation: Comfort/assistance balance alpha"
      - file: executed/08_retain
  - caption: "Does it tune? Ground truth on a virtual cohort"
    chapters:
      - file: executed/10_cohort
      - file: executed/11_closed_loop_thesis_opi
        title: "Closed loop: thesis OPI"
      - file: executed/11_closed_loop_iterated_opi
        title: "Closed loop: iterated OPI"
      - file: executed/11_closed_loop_gp_bo
        title: "Closed loop: GP Bayesian optimisation"
      - file: executed/11_closed_loop_cma_es
        title: "Closed loop: CMA-ES"
      - file: executed/11_closed_loop_random_search
        title: "Closed loop: random search"
      - file: executed/11_closed_loop_clinician_default
        title: "Closed loop: clinician default"
      - file: executed/11_closed_loop_oracle
        title: "Closed loop: oracle (upper bound)"
      - file: executed/11_closed_loop_default_opi
        title: "Closed loop: default OPI (post-decision Q)"
      - file: executed/12_dataset_size
      - file: executed/13_compare
  - caption: "Making OPI tune"
    chapters:
      - file: executed/14_diagnosis
      - file: executed/15_default_opi
      - file: executed/16_deployment
  - caption: "For the clinic"
    chapters:
      - file: executed/17_clinic
      - file: executed/19_calibration
  - caption: Participants
    chapters:
      - glob: executed/participants/*
  - caption: Reproduction
    chapters:
      - file: executed/09_report
