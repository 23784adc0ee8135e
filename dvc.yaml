stages:
  code:
    cmd: python -m elsa_hitl.codedeps data/code
    deps:
    - src/elsa_hitl
    - notebooks
    outs:
    - data/code/01_acquire.md5
    - data/code/02_extract_features.md5
    - data/code/03_build_references.md5
    - data/code/04_build_transitions.md5
    - data/code/05_train.md5
    - data/code/06_validate.md5
    - data/code/07_ablation.md5
    - data/code/08_retain.md5
    - data/code/09_report.md5
    - data/code/10_cohort.md5
    - data/code/11_closed_loop.md5
    - data/code/12_dataset_size.md5
    - data/code/13_compare.md5
    - data/code/14_diagnosis.md5
    - data/code/15_default_opi.md5
    - data/code/16_deployment.md5
    - data/code/17_clinic.md5
    - data/code/18_participant.md5
    - data/code/19_calibration.md5
  acquire:
    cmd: mkdir -p book/executed && papermill --log-level WARNING notebooks/01_acquire.ipynb book/executed/01_acquire.ipynb
      -p source '${acquire.source}' -p participant_id '${acquire.participant_id}' -p seed ${acquire.seed}
      -p n_blocks ${acquire.n_blocks} -p cycles_per_block ${acquire.cycles_per_block} -p rated_cycles
      ${acquire.rated_cycles} -p mass_kg ${acquire.mass_kg} -p speed_kmh ${acquire.speed_kmh} -p side
      '${acquire.side}' -p sample_rate_hz ${acquire.sample_rate_hz} -p corruption_scale ${acquire.corruption_scale}
      -p max_nan_run_s ${acquire.max_nan_run_s} && python -m elsa_hitl.nbclean book/executed/01_acquire.ipynb
    deps:
    - notebooks/01_acquire.ipynb
    - data/code/01_acquire.md5
    params:
    - acquire
    outs:
    - data/raw
    - book/executed/01_acquire.ipynb
  extract_features:
    cmd: mkdir -p book/executed data/features && papermill --log-level WARNING notebooks/02_extract_features.ipynb
      book/executed/02_extract_features.ipynb -p angle_cutoff_hz ${extract_features.angle_cutoff_hz} -p
      f1_cutoff_hz ${extract_features.f1_cutoff_hz} -p torque_cutoff_hz ${extract_features.torque_cutoff_hz}
      -p filter_order ${extract_features.filter_order} -p load_threshold_nm ${extract_features.load_threshold_nm}
      -p bridge_s ${extract_features.bridge_s} -p min_stance_s ${extract_features.min_stance_s} -p match_tol_s
      ${extract_features.match_tol_s} -p hs_confirm_s ${extract_features.hs_confirm_s} -p min_state_trust
      ${extract_features.min_state_trust} -p stride_rel_tol ${extract_features.stride_rel_tol} -p outlier_z
      ${extract_features.outlier_z} -p min_cycles_for_outliers ${extract_features.min_cycles_for_outliers}
      && python -m elsa_hitl.nbclean book/executed/02_extract_features.ipynb
    deps:
    - notebooks/02_extract_features.ipynb
    - data/raw
    - data/code/02_extract_features.md5
    params:
    - extract_features
    outs:
    - data/features
    - book/executed/02_extract_features.ipynb
  build_references:
    cmd: mkdir -p book/executed data/references && papermill --log-level WARNING notebooks/03_build_references.ipynb
      book/executed/03_build_references.ipynb -p source '${build_references.source}' -p moreira_participants
      '${build_references.moreira_participants}' -p speed_far_kmh ${build_references.speed_far_kmh} &&
      python -m elsa_hitl.nbclean book/executed/03_build_references.ipynb
    deps:
    - notebooks/03_build_references.ipynb
    - data/raw
    - data/features
    - data/code/03_build_references.md5
    params:
    - build_references
    outs:
    - data/references
    - book/executed/03_build_references.ipynb
  build_transitions:
    cmd: mkdir -p book/executed data/transitions && papermill --log-level WARNING notebooks/04_build_transitions.ipynb
      book/executed/04_build_transitions.ipynb -p min_cycles_per_block ${build_transitions.min_cycles_per_block}
      -p max_share_ratio ${build_transitions.max_share_ratio} && python -m elsa_hitl.nbclean book/executed/04_build_transitions.ipynb
    deps:
    - notebooks/04_build_transitions.ipynb
    - data/features
    - data/references
    - data/code/04_build_transitions.md5
    params:
    - build_transitions
    outs:
    - data/transitions
    - book/executed/04_build_transitions.ipynb
  train:
    cmd: mkdir -p book/executed data/models && papermill --log-level WARNING notebooks/05_train.ipynb
      book/executed/05_train.ipynb -p gamma ${train.gamma} -p n_iterations ${train.n_iterations} -p tol
      ${train.tol} -p lambda_h ${train.lambda_h} -p alpha ${train.alpha} -p feature_weights '${train.feature_weights}'
      -p R_a_per_dim_scale '${train.R_a_per_dim_scale}' -p sdp_eps ${train.sdp_eps} -p lambda_reg ${train.lambda_reg}
      -p cost_shift_margin ${train.cost_shift_margin} -p use_bias ${train.use_bias} -p reward_on '${train.reward_on}'
      -p state_scaling '${train.state_scaling}' -p state '${train.state}' -p step_limit ${train.step_limit}
      -p small_dataset_transitions ${train.small_dataset_transitions} -p band_from_iteration ${report.band_from_iteration}
      && python -m elsa_hitl.nbclean book/executed/05_train.ipynb
    deps:
    - notebooks/05_train.ipynb
    - data/transitions
    - data/code/05_train.md5
    params:
    - train
    - report.band_from_iteration
    outs:
    - data/models/baseline
    - data/models/small_dataset
    - book/executed/05_train.ipynb
  default_opi:
    cmd: mkdir -p book/executed data/models data/metrics && papermill --log-level WARNING notebooks/15_default_opi.ipynb
      book/executed/15_default_opi.ipynb -p gamma ${default_opi.gamma} -p n_iterations ${default_opi.n_iterations}
      -p tol ${default_opi.tol} -p lambda_h ${default_opi.lambda_h} -p alpha ${default_opi.alpha} -p feature_weights
      '${default_opi.feature_weights}' -p R_a_per_dim_scale '${default_opi.R_a_per_dim_scale}' -p sdp_eps
      ${default_opi.sdp_eps} -p lambda_reg ${default_opi.lambda_reg} -p cost_shift_margin ${default_opi.cost_shift_margin}
      -p use_bias ${default_opi.use_bias} -p reward_on '${default_opi.reward_on}' -p state_scaling '${default_opi.state_scaling}'
      -p state '${default_opi.state}' -p step_limit ${default_opi.step_limit} && python -m elsa_hitl.nbclean
      book/executed/15_default_opi.ipynb
    deps:
    - notebooks/15_default_opi.ipynb
    - data/transitions
    - data/models/baseline
    - data/validation
    - data/closed_loop/cohort
    - data/code/15_default_opi.md5
    params:
    - default_opi
    outs:
    - data/models/default_opi
    - book/executed/15_default_opi.ipynb
    - data/metrics/default_opi_one_step.csv:
        cache: false
    metrics:
    - data/metrics/default_opi.json:
        cache: false
    - data/metrics/default_opi_one_step.json:
        cache: false
  validate:
    cmd: mkdir -p book/executed data/metrics data/validation && papermill --log-level WARNING notebooks/06_validate.ipynb
      book/executed/06_validate.ipynb -p cv_folds ${validate.cv_folds} -p sensitivity_rel ${validate.sensitivity_rel}
      -p saturation_tol ${validate.saturation_tol} -p seed ${validate.seed} -p floor_factor ${validate.floor_factor}
      -p support_tol ${validate.support_tol} -p support_share ${validate.support_share} -p bootstrap_resamples
      ${validate.bootstrap_resamples} -p bootstrap_width ${validate.bootstrap_width} -p oscillation_steps
      ${validate.oscillation_steps} -p oscillation_amplitude ${validate.oscillation_amplitude} -p oscillation_share
      ${validate.oscillation_share} -p settle_tol ${validate.settle_tol} && python -m elsa_hitl.nbclean
      book/executed/06_validate.ipynb
    deps:
    - notebooks/06_validate.ipynb
    - data/models/baseline
    - data/transitions
    - data/code/06_validate.md5
    params:
    - validate
    outs:
    - book/executed/06_validate.ipynb
    - data/validation
    metrics:
    - data/metrics/baseline.json:
        cache: false
    plots:
    - data/metrics/baseline_sensitivity_cdf.csv:
        cache: false
        x: sensitivity
        y: cdf
    - data/metrics/baseline_residual_histogram.csv:
        cache: false
        x: residual
        y: count
    - data/metrics/baseline_cv.csv:
        cache: false
  ablate:
    foreach: ${ablations}
    do:
      cmd: mkdir -p book/executed data/models/ablations data/metrics/ablations && papermill --log-level
        WARNING notebooks/07_ablation.ipynb book/executed/07_ablation_${key}.ipynb -p axis ${key} -p ${key}
        '${item}' -p cv_folds ${validate.cv_folds} -p sensitivity_rel ${validate.sensitivity_rel} -p saturation_tol
        ${validate.saturation_tol} -p seed ${validate.seed} -p floor_factor ${validate.floor_factor} -p
        support_tol ${validate.support_tol} -p support_share ${validate.support_share} -p bootstrap_resamples
        ${validate.bootstrap_resamples} -p bootstrap_width ${validate.bootstrap_width} -p oscillation_steps
        ${validate.oscillation_steps} -p oscillation_amplitude ${validate.oscillation_amplitude} -p oscillation_share
        ${validate.oscillation_share} -p settle_tol ${validate.settle_tol} && python -m elsa_hitl.nbclean
        book/executed/07_ablation_${key}.ipynb
      deps:
      - notebooks/07_ablation.ipynb
      - data/transitions
      - data/models/baseline
      - data/metrics/baseline.json
      - data/validation/baseline.npz
      - data/code/07_ablation.md5
      params:
      - ablations.${key}
      - validate
      outs:
      - data/models/ablations/${key}
      - book/executed/07_ablation_${key}.ipynb
      metrics:
      - data/metrics/ablations/${key}.json:
          cache: false
  retain:
    cmd: mkdir -p book/executed data/models && papermill --log-level WARNING notebooks/08_retain.ipynb
      book/executed/08_retain.ipynb -p min_gain ${retain.min_gain} -p tolerance ${retain.tolerance} -p
      cv_folds ${validate.cv_folds} -p sensitivity_rel ${validate.sensitivity_rel} -p saturation_tol ${validate.saturation_tol}
      -p seed ${validate.seed} -p floor_factor ${validate.floor_factor} -p support_tol ${validate.support_tol}
      -p support_share ${validate.support_share} -p bootstrap_resamples ${validate.bootstrap_resamples}
      -p bootstrap_width ${validate.bootstrap_width} -p oscillation_steps ${validate.oscillation_steps}
      -p oscillation_amplitude ${validate.oscillation_amplitude} -p oscillation_share ${validate.oscillation_share}
      -p settle_tol ${validate.settle_tol} && python -m elsa_hitl.nbclean book/executed/08_retain.ipynb
    deps:
    - notebooks/08_retain.ipynb
    - data/transitions
    - data/models/baseline
    - data/metrics/baseline.json
    - data/metrics/ablations/feature_weights.json
    - data/metrics/ablations/R_a_per_dim_scale.json
    - data/metrics/ablations/gamma.json
    - data/metrics/ablations/lambda_reg.json
    - data/metrics/ablations/lambda_h.json
    - data/metrics/ablations/alpha.json
    - data/code/08_retain.md5
    params:
    - retain
    - validate
    outs:
    - data/models/retained
    - book/executed/08_retain.ipynb
    - data/metrics/retain_decisions.json:
        cache: false
    metrics:
    - data/metrics/retained.json:
        cache: false
  report:
    cmd: mkdir -p book/executed data/metrics && papermill --log-level WARNING notebooks/09_report.ipynb
      book/executed/09_report.ipynb -p band_from_iteration ${report.band_from_iteration} && python -m
      elsa_hitl.nbclean book/executed/09_report.ipynb
    deps:
    - notebooks/09_report.ipynb
    - data/transitions
    - data/models/baseline
    - data/models/small_dataset
    - data/models/ablations/feature_weights
    - data/models/ablations/R_a_per_dim_scale
    - data/models/ablations/gamma
    - data/models/ablations/lambda_reg
    - data/models/ablations/lambda_h
    - data/models/ablations/alpha
    - data/models/retained
    - data/metrics/baseline.json
    - data/metrics/ablations/feature_weights.json
    - data/metrics/ablations/R_a_per_dim_scale.json
    - data/metrics/ablations/gamma.json
    - data/metrics/ablations/lambda_reg.json
    - data/metrics/ablations/lambda_h.json
    - data/metrics/ablations/alpha.json
    - data/metrics/retained.json
    - data/metrics/retain_decisions.json
    - data/code/09_report.md5
    params:
    - report
    outs:
    - book/executed/09_report.ipynb
    - data/metrics/reproduction_report.csv:
        cache: false
  cohort:
    cmd: mkdir -p book/executed data/closed_loop && papermill --log-level WARNING notebooks/10_cohort.ipynb
      book/executed/10_cohort.ipynb -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds}
      -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed}
      -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha}
      -p feature_weights '${closed_loop.feature_weights}' -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration}
      -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration} -p iterated_opi_every ${closed_loop.iterated_opi_every}
      -p default_opi_exploration ${closed_loop.default_opi_exploration} -p default_opi_every ${closed_loop.default_opi_every}
      -p deployment_exploration ${closed_loop.deployment_exploration} -p deployment_blocks ${closed_loop.deployment_blocks}
      -p gp_bo_initial ${closed_loop.gp_bo_initial} -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates
      ${closed_loop.gp_bo_candidates} -p cma_sigma0 ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize}
      -p dataset_sizes '${closed_loop.dataset_sizes}' -p dataset_deployed ${closed_loop.dataset_deployed}
      -p dataset_seeds ${closed_loop.dataset_seeds} -p interval ${closed_loop.interval} -p n_boot ${closed_loop.n_boot}
      -p scheduler '${closed_loop.scheduler}' -p workers ${closed_loop.workers} -p chunk ${closed_loop.chunk}
      && python -m elsa_hitl.nbclean book/executed/10_cohort.ipynb
    deps:
    - notebooks/10_cohort.ipynb
    - data/code/10_cohort.md5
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
        book/executed/11_closed_loop_${item}.ipynb -p strategy '${item}' -p participants ${closed_loop.participants}
        -p seeds ${closed_loop.seeds} -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed}
        -p seed ${closed_loop.seed} -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h}
        -p alpha ${closed_loop.alpha} -p feature_weights '${closed_loop.feature_weights}' -p thesis_opi_exploration
        ${closed_loop.thesis_opi_exploration} -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration}
        -p iterated_opi_every ${closed_loop.iterated_opi_every} -p default_opi_exploration ${closed_loop.default_opi_exploration}
        -p default_opi_every ${closed_loop.default_opi_every} -p deployment_exploration ${closed_loop.deployment_exploration}
        -p deployment_blocks ${closed_loop.deployment_blocks} -p gp_bo_initial ${closed_loop.gp_bo_initial}
        -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates ${closed_loop.gp_bo_candidates} -p cma_sigma0
        ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize} -p dataset_sizes '${closed_loop.dataset_sizes}'
        -p dataset_deployed ${closed_loop.dataset_deployed} -p dataset_seeds ${closed_loop.dataset_seeds}
        -p interval ${closed_loop.interval} -p n_boot ${closed_loop.n_boot} -p scheduler '${closed_loop.scheduler}'
        -p workers ${closed_loop.workers} -p chunk ${closed_loop.chunk} && python -m elsa_hitl.nbclean
        book/executed/11_closed_loop_${item}.ipynb
      deps:
      - notebooks/11_closed_loop.ipynb
      - data/closed_loop/cohort
      - data/code/11_closed_loop.md5
      params:
      - closed_loop
      outs:
      - data/closed_loop/runs/${item}
      - book/executed/11_closed_loop_${item}.ipynb
  closed_loop_default_opi:
    cmd: mkdir -p book/executed data/closed_loop/runs && papermill --log-level WARNING notebooks/11_closed_loop.ipynb
      book/executed/11_closed_loop_default_opi.ipynb -p strategy 'default_opi' -p participants ${closed_loop.participants}
      -p seeds ${closed_loop.seeds} -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed}
      -p seed ${closed_loop.seed} -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h}
      -p alpha ${closed_loop.alpha} -p feature_weights '${closed_loop.feature_weights}' -p thesis_opi_exploration
      ${closed_loop.thesis_opi_exploration} -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration}
      -p iterated_opi_every ${closed_loop.iterated_opi_every} -p default_opi_exploration ${closed_loop.default_opi_exploration}
      -p default_opi_every ${closed_loop.default_opi_every} -p deployment_exploration ${closed_loop.deployment_exploration}
      -p deployment_blocks ${closed_loop.deployment_blocks} -p gp_bo_initial ${closed_loop.gp_bo_initial}
      -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates ${closed_loop.gp_bo_candidates} -p cma_sigma0
      ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize} -p dataset_sizes '${closed_loop.dataset_sizes}'
      -p dataset_deployed ${closed_loop.dataset_deployed} -p dataset_seeds ${closed_loop.dataset_seeds}
      -p interval ${closed_loop.interval} -p n_boot ${closed_loop.n_boot} -p scheduler '${closed_loop.scheduler}'
      -p workers ${closed_loop.workers} -p chunk ${closed_loop.chunk} && python -m elsa_hitl.nbclean book/executed/11_closed_loop_default_opi.ipynb
    deps:
    - notebooks/11_closed_loop.ipynb
    - data/closed_loop/cohort
    - data/models/default_opi
    - data/code/11_closed_loop.md5
    params:
    - closed_loop
    outs:
    - data/closed_loop/runs/default_opi
    - book/executed/11_closed_loop_default_opi.ipynb
  dataset_size:
    cmd: mkdir -p book/executed data/closed_loop && papermill --log-level WARNING notebooks/12_dataset_size.ipynb
      book/executed/12_dataset_size.ipynb -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds}
      -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed}
      -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha}
      -p feature_weights '${closed_loop.feature_weights}' -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration}
      -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration} -p iterated_opi_every ${closed_loop.iterated_opi_every}
      -p default_opi_exploration ${closed_loop.default_opi_exploration} -p default_opi_every ${closed_loop.default_opi_every}
      -p deployment_exploration ${closed_loop.deployment_exploration} -p deployment_blocks ${closed_loop.deployment_blocks}
      -p gp_bo_initial ${closed_loop.gp_bo_initial} -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates
      ${closed_loop.gp_bo_candidates} -p cma_sigma0 ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize}
      -p dataset_sizes '${closed_loop.dataset_sizes}' -p dataset_deployed ${closed_loop.dataset_deployed}
      -p dataset_seeds ${closed_loop.dataset_seeds} -p interval ${closed_loop.interval} -p n_boot ${closed_loop.n_boot}
      -p scheduler '${closed_loop.scheduler}' -p workers ${closed_loop.workers} -p chunk ${closed_loop.chunk}
      && python -m elsa_hitl.nbclean book/executed/12_dataset_size.ipynb
    deps:
    - notebooks/12_dataset_size.ipynb
    - data/closed_loop/cohort
    - data/code/12_dataset_size.md5
    params:
    - closed_loop
    outs:
    - data/closed_loop/dataset_size
    - book/executed/12_dataset_size.ipynb
  deployment:
    cmd: mkdir -p book/executed data/closed_loop data/metrics && papermill --log-level WARNING notebooks/16_deployment.ipynb
      book/executed/16_deployment.ipynb -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds}
      -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed}
      -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha}
      -p feature_weights '${closed_loop.feature_weights}' -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration}
      -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration} -p iterated_opi_every ${closed_loop.iterated_opi_every}
      -p default_opi_exploration ${closed_loop.default_opi_exploration} -p default_opi_every ${closed_loop.default_opi_every}
      -p deployment_exploration ${closed_loop.deployment_exploration} -p deployment_blocks ${closed_loop.deployment_blocks}
      -p gp_bo_initial ${closed_loop.gp_bo_initial} -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates
      ${closed_loop.gp_bo_candidates} -p cma_sigma0 ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize}
      -p dataset_sizes '${closed_loop.dataset_sizes}' -p dataset_deployed ${closed_loop.dataset_deployed}
      -p dataset_seeds ${closed_loop.dataset_seeds} -p interval ${closed_loop.interval} -p n_boot ${closed_loop.n_boot}
      -p scheduler '${closed_loop.scheduler}' -p workers ${closed_loop.workers} -p chunk ${closed_loop.chunk}
      && python -m elsa_hitl.nbclean book/executed/16_deployment.ipynb
    deps:
    - notebooks/16_deployment.ipynb
    - data/closed_loop/cohort
    - data/models/default_opi
    - data/code/16_deployment.md5
    params:
    - closed_loop
    outs:
    - data/closed_loop/deployment
    - book/executed/16_deployment.ipynb
    metrics:
    - data/metrics/deployment.json:
        cache: false
  compare:
    cmd: mkdir -p book/executed data/closed_loop data/metrics && papermill --log-level WARNING notebooks/13_compare.ipynb
      book/executed/13_compare.ipynb -p participants ${closed_loop.participants} -p seeds ${closed_loop.seeds}
      -p budget ${closed_loop.budget} -p cohort_seed ${closed_loop.cohort_seed} -p seed ${closed_loop.seed}
      -p threshold ${closed_loop.threshold} -p lambda_h ${closed_loop.lambda_h} -p alpha ${closed_loop.alpha}
      -p feature_weights '${closed_loop.feature_weights}' -p thesis_opi_exploration ${closed_loop.thesis_opi_exploration}
      -p iterated_opi_exploration ${closed_loop.iterated_opi_exploration} -p iterated_opi_every ${closed_loop.iterated_opi_every}
      -p default_opi_exploration ${closed_loop.default_opi_exploration} -p default_opi_every ${closed_loop.default_opi_every}
      -p deployment_exploration ${closed_loop.deployment_exploration} -p deployment_blocks ${closed_loop.deployment_blocks}
      -p gp_bo_initial ${closed_loop.gp_bo_initial} -p gp_bo_xi ${closed_loop.gp_bo_xi} -p gp_bo_candidates
      ${closed_loop.gp_bo_candidates} -p cma_sigma0 ${closed_loop.cma_sigma0} -p cma_popsize ${closed_loop.cma_popsize}
      -p dataset_sizes '${closed_loop.dataset_sizes}' -p dataset_deployed ${closed_loop.dataset_deployed}
      -p dataset_seeds ${closed_loop.dataset_seeds} -p interval ${closed_loop.interval} -p n_boot ${closed_loop.n_boot}
      -p scheduler '${closed_loop.scheduler}' -p workers ${closed_loop.workers} -p chunk ${closed_loop.chunk}
      && python -m elsa_hitl.nbclean book/executed/13_compare.ipynb
    deps:
    - notebooks/13_compare.ipynb
    - data/closed_loop/runs/thesis_opi
    - data/closed_loop/runs/iterated_opi
    - data/closed_loop/runs/gp_bo
    - data/closed_loop/runs/cma_es
    - data/closed_loop/runs/random_search
    - data/closed_loop/runs/clinician_default
    - data/closed_loop/runs/oracle
    - data/closed_loop/runs/default_opi
    - data/code/13_compare.md5
    params:
    - closed_loop
    outs:
    - data/closed_loop/compare
    - book/executed/13_compare.ipynb
    metrics:
    - data/metrics/closed_loop.json:
        cache: false
  diagnosis:
    cmd: mkdir -p book/executed data/diagnosis && papermill --log-level WARNING notebooks/14_diagnosis.ipynb
      book/executed/14_diagnosis.ipynb -p floor_factor ${validate.floor_factor} && python -m elsa_hitl.nbclean
      book/executed/14_diagnosis.ipynb
    deps:
    - notebooks/14_diagnosis.ipynb
    - data/transitions
    - data/models/baseline
    - data/closed_loop/cohort
    - data/closed_loop/runs/thesis_opi
    - data/closed_loop/dataset_size
    - data/metrics/ablations
    - data/code/14_diagnosis.md5
    params:
    - validate.floor_factor
    outs:
    - data/diagnosis
    - book/executed/14_diagnosis.ipynb
  calibration:
    cmd: mkdir -p book/executed data/metrics && papermill --log-level WARNING notebooks/19_calibration.ipynb
      book/executed/19_calibration.ipynb -p participants ${calibration.participants} -p seeds ${calibration.seeds}
      -p workers ${calibration.workers} -p split_seed ${calibration.split_seed} -p cohort_seed ${closed_loop.cohort_seed}
      -p walk_seed ${closed_loop.seed} -p deployment_exploration ${closed_loop.deployment_exploration}
      -p deployment_blocks ${closed_loop.deployment_blocks} -p gamma ${default_opi.gamma} -p n_iterations
      ${default_opi.n_iterations} -p tol ${default_opi.tol} -p lambda_h ${default_opi.lambda_h} -p alpha
      ${default_opi.alpha} -p feature_weights '${default_opi.feature_weights}' -p R_a_per_dim_scale '${default_opi.R_a_per_dim_scale}'
      -p sdp_eps ${default_opi.sdp_eps} -p lambda_reg ${default_opi.lambda_reg} -p cost_shift_margin ${default_opi.cost_shift_margin}
      -p use_bias ${default_opi.use_bias} -p reward_on '${default_opi.reward_on}' -p state_scaling '${default_opi.state_scaling}'
      -p state '${default_opi.state}' -p step_limit ${default_opi.step_limit} -p resamples ${clinic.resamples}
      -p ensemble_seed ${clinic.seed} -p level ${clinic.level} && python -m elsa_hitl.nbclean book/executed/19_calibration.ipynb
    deps:
    - notebooks/19_calibration.ipynb
    - data/code/19_calibration.md5
    params:
    - calibration
    - closed_loop.cohort_seed
    - closed_loop.seed
    - closed_loop.deployment_exploration
    - closed_loop.deployment_blocks
    - default_opi
    - clinic.resamples
    - clinic.seed
    - clinic.level
    outs:
    - data/calibration
    - book/executed/19_calibration.ipynb
    metrics:
    - data/metrics/calibration.json:
        cache: false
  clinic:
    cmd: mkdir -p book/executed data/metrics && papermill --log-level WARNING notebooks/17_clinic.ipynb
      book/executed/17_clinic.ipynb -p resamples ${clinic.resamples} -p seed ${clinic.seed} -p level ${clinic.level}
      -p support_distance ${clinic.support_distance} -p angle_cutoff_hz ${extract_features.angle_cutoff_hz}
      -p f1_cutoff_hz ${extract_features.f1_cutoff_hz} -p torque_cutoff_hz ${extract_features.torque_cutoff_hz}
      -p filter_order ${extract_features.filter_order} -p load_threshold_nm ${extract_features.load_threshold_nm}
      -p bridge_s ${extract_features.bridge_s} -p min_stance_s ${extract_features.min_stance_s} -p match_tol_s
      ${extract_features.match_tol_s} -p hs_confirm_s ${extract_features.hs_confirm_s} -p min_state_trust
      ${extract_features.min_state_trust} -p stride_rel_tol ${extract_features.stride_rel_tol} -p outlier_z
      ${extract_features.outlier_z} -p min_cycles_for_outliers ${extract_features.min_cycles_for_outliers}
      -p speed_far_kmh ${build_references.speed_far_kmh} -p min_cycles_per_block ${build_transitions.min_cycles_per_block}
      -p max_nan_run_s ${acquire.max_nan_run_s} && python -m elsa_hitl.nbclean book/executed/17_clinic.ipynb
    deps:
    - notebooks/17_clinic.ipynb
    - data/raw
    - data/references
    - data/transitions
    - data/calibration
    - data/models/default_opi
    - data/code/17_clinic.md5
    outs:
    - data/clinic
    - book/executed/17_clinic.ipynb
    metrics:
    - data/metrics/clinic.json:
        cache: false
  participant:
    foreach: ${participants}
    do:
      cmd: mkdir -p book/executed/participants data/participants data/metrics/participants && papermill
        --log-level WARNING notebooks/18_participant.ipynb book/executed/participants/${key}.ipynb -p
        participant_id '${key}' -p folder '${item}' -p angle_cutoff_hz ${extract_features.angle_cutoff_hz}
        -p f1_cutoff_hz ${extract_features.f1_cutoff_hz} -p torque_cutoff_hz ${extract_features.torque_cutoff_hz}
        -p filter_order ${extract_features.filter_order} -p load_threshold_nm ${extract_features.load_threshold_nm}
        -p bridge_s ${extract_features.bridge_s} -p min_stance_s ${extract_features.min_stance_s} -p match_tol_s
        ${extract_features.match_tol_s} -p hs_confirm_s ${extract_features.hs_confirm_s} -p min_state_trust
        ${extract_features.min_state_trust} -p stride_rel_tol ${extract_features.stride_rel_tol} -p outlier_z
        ${extract_features.outlier_z} -p min_cycles_for_outliers ${extract_features.min_cycles_for_outliers}
        -p source '${build_references.source}' -p moreira_participants '${build_references.moreira_participants}'
        -p speed_far_kmh ${build_references.speed_far_kmh} -p min_cycles_per_block ${build_transitions.min_cycles_per_block}
        -p max_share_ratio ${build_transitions.max_share_ratio} -p max_nan_run_s ${acquire.max_nan_run_s}
        -p gamma ${default_opi.gamma} -p n_iterations ${default_opi.n_iterations} -p tol ${default_opi.tol}
        -p lambda_h ${default_opi.lambda_h} -p alpha ${default_opi.alpha} -p feature_weights '${default_opi.feature_weights}'
        -p R_a_per_dim_scale '${default_opi.R_a_per_dim_scale}' -p sdp_eps ${default_opi.sdp_eps} -p lambda_reg
        ${default_opi.lambda_reg} -p cost_shift_margin ${default_opi.cost_shift_margin} -p use_bias ${default_opi.use_bias}
        -p reward_on '${default_opi.reward_on}' -p state_scaling '${default_opi.state_scaling}' -p state
        '${default_opi.state}' -p step_limit ${default_opi.step_limit} -p cv_folds ${validate.cv_folds}
        -p sensitivity_rel ${validate.sensitivity_rel} -p saturation_tol ${validate.saturation_tol} -p
        validate_seed ${validate.seed} -p floor_factor ${validate.floor_factor} -p support_tol ${validate.support_tol}
        -p support_share ${validate.support_share} -p bootstrap_resamples ${validate.bootstrap_resamples}
        -p bootstrap_width ${validate.bootstrap_width} -p oscillation_steps ${validate.oscillation_steps}
        -p oscillation_amplitude ${validate.oscillation_amplitude} -p oscillation_share ${validate.oscillation_share}
        -p settle_tol ${validate.settle_tol} -p resamples ${clinic.resamples} -p seed ${clinic.seed} -p
        level ${clinic.level} -p support_distance ${clinic.support_distance} && python -m elsa_hitl.nbclean
        book/executed/participants/${key}.ipynb && python -m elsa_hitl.nbtitle book/executed/participants/${key}.ipynb
        'Participant ${key}'
      deps:
      - notebooks/18_participant.ipynb
      - ${item}
      - data/calibration
      - data/code/18_participant.md5
      params:
      - participants.${key}
      - extract_features
      - build_references
      - build_transitions
      - acquire.max_nan_run_s
      - default_opi
      - validate
      - clinic
      outs:
      - data/participants/${key}
      - book/executed/participants/${key}.ipynb
      metrics:
      - data/metrics/participants/${key}.json:
          cache: false
  book:
    cmd: jupyter-book build book --warningiserror --keep-going --quiet && rm -f book/_build/html/.buildinfo
    deps:
    - book/_config.yml
    - book/_toc.yml
    - book/_ext/elsa_book.py
    - book/intro.md
    - book/framework.md
    - data/closed_loop/compare
    - data/clinic
    - data/metrics
    - book/executed/participants
    - book/executed/01_acquire.ipynb
    - book/executed/02_extract_features.ipynb
    - book/executed/03_build_references.ipynb
    - book/executed/04_build_transitions.ipynb
    - book/executed/05_train.ipynb
    - book/executed/06_validate.ipynb
    - book/executed/07_ablation_feature_weights.ipynb
    - book/executed/07_ablation_R_a_per_dim_scale.ipynb
    - book/executed/07_ablation_gamma.ipynb
    - book/executed/07_ablation_lambda_reg.ipynb
    - book/executed/07_ablation_lambda_h.ipynb
    - book/executed/07_ablation_alpha.ipynb
    - book/executed/08_retain.ipynb
    - book/executed/09_report.ipynb
    - book/executed/10_cohort.ipynb
    - book/executed/11_closed_loop_thesis_opi.ipynb
    - book/executed/11_closed_loop_iterated_opi.ipynb
    - book/executed/11_closed_loop_gp_bo.ipynb
    - book/executed/11_closed_loop_cma_es.ipynb
    - book/executed/11_closed_loop_random_search.ipynb
    - book/executed/11_closed_loop_clinician_default.ipynb
    - book/executed/11_closed_loop_oracle.ipynb
    - book/executed/11_closed_loop_default_opi.ipynb
    - book/executed/12_dataset_size.ipynb
    - book/executed/13_compare.ipynb
    - book/executed/14_diagnosis.ipynb
    - book/executed/15_default_opi.ipynb
    - book/executed/16_deployment.ipynb
    - book/executed/17_clinic.ipynb
    - book/executed/19_calibration.ipynb
    params:
    - ablations
    - participants
    outs:
    - book/_build/html
