# Stages of the closed-loop study (issue 13), in dvc.yaml's `stages:` schema, for the lead to merge
# into dvc.yaml. Library deps are the notebooks' import closures (scripts/sync_dvc_deps.py).
stages:
  cohort:
    cmd: mkdir -p book/executed data/closed_loop && papermill --log-level WARNING notebooks/10_cohort.ipynb book/executed/10_cohort.ipynb
      -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds} -p budget ${closed_loop.budget}
      -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed} -p threshold ${closed_loop.threshold}
      -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha} -p feature_weights "${closed_loop.feature_weights}"
      -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration} -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration}
      -p iterated_opi_every ${closed_loop.iterated_opi_every} -p gp_bo_initial ${closed_loop.gp_bo_initial} -p gp_bo_xi
      ${closed_loop.gp_bo_xi} -p gp_bo_candidates ${closed_loop.gp_bo_candidates} -p cma_sigma0 ${closed_loop.cma_sigma0}
      -p cma_popsize ${closed_loop.cma_popsize} -p dataset_sizes "${closed_loop.dataset_sizes}" -p dataset_deployed
      ${closed_loop.dataset_deployed} -p dataset_seeds ${closed_loop.dataset_seeds} -p interval ${closed_loop.interval}
      -p n_boot ${closed_loop.n_boot} -p scheduler "${closed_loop.scheduler}" -p workers ${closed_loop.workers}
      -p chunk ${closed_loop.chunk} && python -m elsa_hitl.nbclean book/executed/10_cohort.ipynb
    deps:
    - notebooks/10_cohort.ipynb
    - src/elsa_hitl/device.py
    - src/elsa_hitl/evaluation/closed_loop.py
    - src/elsa_hitl/evaluation/environment.py
    - src/elsa_hitl/evaluation/strategies/__init__.py
    - src/elsa_hitl/evaluation/strategies/base.py
    - src/elsa_hitl/evaluation/strategies/bo.py
    - src/elsa_hitl/evaluation/strategies/cmaes.py
    - src/elsa_hitl/evaluation/strategies/opi.py
    - src/elsa_hitl/evaluation/strategies/simple.py
    - src/elsa_hitl/evaluation/study.py
    - src/elsa_hitl/figures/closed_loop.py
    - src/elsa_hitl/figures/style.py
    - src/elsa_hitl/gait/events.py
    - src/elsa_hitl/gait/extract.py
    - src/elsa_hitl/gait/features.py
    - src/elsa_hitl/gait/references.py
    - src/elsa_hitl/healthy.py
    - src/elsa_hitl/learn/config.py
    - src/elsa_hitl/learn/opi.py
    - src/elsa_hitl/learn/reward.py
    - src/elsa_hitl/learn/transitions.py
    - src/elsa_hitl/paths.py
    - src/elsa_hitl/rawdata.py
    - src/elsa_hitl/resources/ankle_torque_quesada2016_falisse.csv
    - src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv
    - src/elsa_hitl/resources/references_moreira2021_P1.csv
    - src/elsa_hitl/sim/ankle_model.py
    - src/elsa_hitl/sim/cohort.py
    - src/elsa_hitl/sim/participant.py
    - src/elsa_hitl/sim/protocol.py
    - src/elsa_hitl/sim/ratings.py
    - src/elsa_hitl/sim/recording.py
    - src/elsa_hitl/sim/truth.py
    - src/elsa_hitl/stages/closed_loop.py
    - src/elsa_hitl/stages/cohort.py
    - src/elsa_hitl/stages/common.py
    params:
    - closed_loop
    outs:
    - data/closed_loop/cohort
    - book/executed/10_cohort.ipynb
  closed_loop:
    foreach:
    - thesis_opi
    - iterated_opi
    - gp_bo
    - cma_es
    - random_search
    - clinician_default
    - oracle
    do:
      cmd: mkdir -p book/executed data/closed_loop/runs && papermill --log-level WARNING notebooks/11_closed_loop.ipynb
        book/executed/11_closed_loop_${item}.ipynb -p strategy "${item}" -p participants ${closed_loop.participants}
        -p seeds ${closed_loop.seeds} -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed}
        -p seed ${closed_loop.seed} -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p
        alpha ${closed_loop.alpha} -p feature_weights "${closed_loop.feature_weights}" -p thesis_opi_exploration
        ${closed_loop.thesis_opi_exploration} -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration}
        -p iterated_opi_every ${closed_loop.iterated_opi_every} -p gp_bo_initial ${closed_loop.gp_bo_initial} -p
        gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates ${closed_loop.gp_bo_candidates} -p cma_sigma0 ${closed_loop.cma_sigma0}
        -p cma_popsize ${closed_loop.cma_popsize} -p dataset_sizes "${closed_loop.dataset_sizes}" -p dataset_deployed
        ${closed_loop.dataset_deployed} -p dataset_seeds ${closed_loop.dataset_seeds} -p interval ${closed_loop.interval}
        -p n_boot ${closed_loop.n_boot} -p scheduler "${closed_loop.scheduler}" -p workers ${closed_loop.workers}
        -p chunk ${closed_loop.chunk} && python -m elsa_hitl.nbclean book/executed/11_closed_loop_${item}.ipynb
      deps:
      - notebooks/11_closed_loop.ipynb
      - data/closed_loop/cohort
      - src/elsa_hitl/device.py
      - src/elsa_hitl/evaluation/closed_loop.py
      - src/elsa_hitl/evaluation/environment.py
      - src/elsa_hitl/evaluation/strategies/__init__.py
      - src/elsa_hitl/evaluation/strategies/base.py
      - src/elsa_hitl/evaluation/strategies/bo.py
      - src/elsa_hitl/evaluation/strategies/cmaes.py
      - src/elsa_hitl/evaluation/strategies/opi.py
      - src/elsa_hitl/evaluation/strategies/simple.py
      - src/elsa_hitl/evaluation/study.py
      - src/elsa_hitl/figures/closed_loop.py
      - src/elsa_hitl/figures/style.py
      - src/elsa_hitl/gait/events.py
      - src/elsa_hitl/gait/extract.py
      - src/elsa_hitl/gait/features.py
      - src/elsa_hitl/gait/references.py
      - src/elsa_hitl/healthy.py
      - src/elsa_hitl/learn/config.py
      - src/elsa_hitl/learn/opi.py
      - src/elsa_hitl/learn/reward.py
      - src/elsa_hitl/learn/transitions.py
      - src/elsa_hitl/paths.py
      - src/elsa_hitl/rawdata.py
      - src/elsa_hitl/resources/ankle_torque_quesada2016_falisse.csv
      - src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv
      - src/elsa_hitl/resources/references_moreira2021_P1.csv
      - src/elsa_hitl/sim/ankle_model.py
      - src/elsa_hitl/sim/cohort.py
      - src/elsa_hitl/sim/participant.py
      - src/elsa_hitl/sim/protocol.py
      - src/elsa_hitl/sim/ratings.py
      - src/elsa_hitl/sim/recording.py
      - src/elsa_hitl/sim/truth.py
      - src/elsa_hitl/stages/closed_loop.py
      - src/elsa_hitl/stages/common.py
      params:
      - closed_loop
      outs:
      - data/closed_loop/runs/${item}
      - book/executed/11_closed_loop_${item}.ipynb
  dataset_size:
    cmd: mkdir -p book/executed data/closed_loop && papermill --log-level WARNING notebooks/12_dataset_size.ipynb
      book/executed/12_dataset_size.ipynb -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds}
      -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed} -p threshold
      ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha} -p feature_weights
      "${closed_loop.feature_weights}" -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration} -p iterated_opi_exploration
      ${closed_loop.iterated_opi_exploration} -p iterated_opi_every ${closed_loop.iterated_opi_every} -p gp_bo_initial
      ${closed_loop.gp_bo_initial} -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates ${closed_loop.gp_bo_candidates}
      -p cma_sigma0 ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize} -p dataset_sizes "${closed_loop.dataset_sizes}"
      -p dataset_deployed ${closed_loop.dataset_deployed} -p dataset_seeds ${closed_loop.dataset_seeds} -p interval
      ${closed_loop.interval} -p n_boot ${closed_loop.n_boot} -p scheduler "${closed_loop.scheduler}" -p workers
      ${closed_loop.workers} -p chunk ${closed_loop.chunk} && python -m elsa_hitl.nbclean book/executed/12_dataset_size.ipynb
    deps:
    - notebooks/12_dataset_size.ipynb
    - data/closed_loop/cohort
    - src/elsa_hitl/device.py
    - src/elsa_hitl/evaluation/closed_loop.py
    - src/elsa_hitl/evaluation/environment.py
    - src/elsa_hitl/evaluation/strategies/__init__.py
    - src/elsa_hitl/evaluation/strategies/base.py
    - src/elsa_hitl/evaluation/strategies/bo.py
    - src/elsa_hitl/evaluation/strategies/cmaes.py
    - src/elsa_hitl/evaluation/strategies/opi.py
    - src/elsa_hitl/evaluation/strategies/simple.py
    - src/elsa_hitl/evaluation/study.py
    - src/elsa_hitl/figures/closed_loop.py
    - src/elsa_hitl/figures/style.py
    - src/elsa_hitl/gait/events.py
    - src/elsa_hitl/gait/extract.py
    - src/elsa_hitl/gait/features.py
    - src/elsa_hitl/gait/references.py
    - src/elsa_hitl/healthy.py
    - src/elsa_hitl/learn/config.py
    - src/elsa_hitl/learn/opi.py
    - src/elsa_hitl/learn/reward.py
    - src/elsa_hitl/learn/transitions.py
    - src/elsa_hitl/paths.py
    - src/elsa_hitl/rawdata.py
    - src/elsa_hitl/resources/ankle_torque_quesada2016_falisse.csv
    - src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv
    - src/elsa_hitl/resources/references_moreira2021_P1.csv
    - src/elsa_hitl/sim/ankle_model.py
    - src/elsa_hitl/sim/cohort.py
    - src/elsa_hitl/sim/participant.py
    - src/elsa_hitl/sim/protocol.py
    - src/elsa_hitl/sim/ratings.py
    - src/elsa_hitl/sim/recording.py
    - src/elsa_hitl/sim/truth.py
    - src/elsa_hitl/stages/closed_loop.py
    - src/elsa_hitl/stages/common.py
    - src/elsa_hitl/stages/dataset_size.py
    params:
    - closed_loop
    outs:
    - data/closed_loop/dataset_size
    - book/executed/12_dataset_size.ipynb
  compare:
    cmd: mkdir -p book/executed data/closed_loop data/metrics && papermill --log-level WARNING notebooks/13_compare.ipynb
      book/executed/13_compare.ipynb -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds} -p
      budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed} -p threshold
      ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha} -p feature_weights
      "${closed_loop.feature_weights}" -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration} -p iterated_opi_exploration
      ${closed_loop.iterated_opi_exploration} -p iterated_opi_every ${closed_loop.iterated_opi_every} -p gp_bo_initial
      ${closed_loop.gp_bo_initial} -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates ${closed_loop.gp_bo_candidates}
      -p cma_sigma0 ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize} -p dataset_sizes "${closed_loop.dataset_sizes}"
      -p dataset_deployed ${closed_loop.dataset_deployed} -p dataset_seeds ${closed_loop.dataset_seeds} -p interval
      ${closed_loop.interval} -p n_boot ${closed_loop.n_boot} -p scheduler "${closed_loop.scheduler}" -p workers
      ${closed_loop.workers} -p chunk ${closed_loop.chunk} && python -m elsa_hitl.nbclean book/executed/13_compare.ipynb
    deps:
    - notebooks/13_compare.ipynb
    - data/closed_loop/runs/thesis_opi
    - data/closed_loop/runs/iterated_opi
    - data/closed_loop/runs/gp_bo
    - data/closed_loop/runs/cma_es
    - data/closed_loop/runs/random_search
    - data/closed_loop/runs/clinician_default
    - data/closed_loop/runs/oracle
    - src/elsa_hitl/device.py
    - src/elsa_hitl/evaluation/closed_loop.py
    - src/elsa_hitl/evaluation/environment.py
    - src/elsa_hitl/evaluation/strategies/__init__.py
    - src/elsa_hitl/evaluation/strategies/base.py
    - src/elsa_hitl/evaluation/strategies/bo.py
    - src/elsa_hitl/evaluation/strategies/cmaes.py
    - src/elsa_hitl/evaluation/strategies/opi.py
    - src/elsa_hitl/evaluation/strategies/simple.py
    - src/elsa_hitl/evaluation/study.py
    - src/elsa_hitl/figures/closed_loop.py
    - src/elsa_hitl/figures/style.py
    - src/elsa_hitl/gait/events.py
    - src/elsa_hitl/gait/extract.py
    - src/elsa_hitl/gait/features.py
    - src/elsa_hitl/gait/references.py
    - src/elsa_hitl/healthy.py
    - src/elsa_hitl/learn/config.py
    - src/elsa_hitl/learn/opi.py
    - src/elsa_hitl/learn/reward.py
    - src/elsa_hitl/learn/transitions.py
    - src/elsa_hitl/paths.py
    - src/elsa_hitl/rawdata.py
    - src/elsa_hitl/resources/ankle_torque_quesada2016_falisse.csv
    - src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv
    - src/elsa_hitl/resources/references_moreira2021_P1.csv
    - src/elsa_hitl/sim/ankle_model.py
    - src/elsa_hitl/sim/cohort.py
    - src/elsa_hitl/sim/participant.py
    - src/elsa_hitl/sim/protocol.py
    - src/elsa_hitl/sim/ratings.py
    - src/elsa_hitl/sim/recording.py
    - src/elsa_hitl/sim/truth.py
    - src/elsa_hitl/stages/closed_loop.py
    - src/elsa_hitl/stages/common.py
    - src/elsa_hitl/stages/compare.py
    params:
    - closed_loop
    outs:
    - data/closed_loop/compare
    - book/executed/13_compare.ipynb
    metrics:
    - data/metrics/closed_loop.json:
        cache: false
