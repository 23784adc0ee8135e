# One section per stage; a stage's notebook mirrors its section in its `parameters` cell.
acquire:
  # "virtual" simulates the embedded default participant; a folder path imports a lab's
  # recordings in the raw data contract (design.md), e.g. /data/elsa/P03
  source: virtual
  participant_id: VP01      # virtual only: folder name under data/raw/
  seed: 20240601            # every random draw of the simulation
  n_blocks: 53              # Section 7.1.3: 52 real transitions
  cycles_per_block: 60      # Section 7.1.2
  rated_cycles: 15          # ratings collected over the last 15 cycles of a block
  mass_kg: 75.0
  speed_kmh: 1.0            # the speed of the bundled healthy reference
  side: right
  sample_rate_hz: 500.0
  corruption_scale: 1.0     # x default rates of missed/double heel strikes and dropouts
  max_nan_run_s: 0.5        # longest run of empty samples accepted on import

extract_features:
  angle_cutoff_hz: 12.0     # Butterworth low-pass of the angle (zero phase)
  f1_cutoff_hz: 20.0        # ... of the angle from which t_MPA and f1 are read (docs/decisions.md)
  torque_cutoff_hz: 20.0    # ... and of the torque
  filter_order: 4
  load_threshold_nm: 2.0    # |torque| above this: the limb is loaded (stance)
  bridge_s: 0.35            # unloaded gaps bridged inside stance (rollover zero crossing)
  min_stance_s: 0.3
  match_tol_s: 0.04         # state-channel and loading heel strikes closer than this agree
  hs_confirm_s: 0.15        # ... or loading that follows a state-channel heel strike this soon
  min_state_trust: 0.5      # below this share of confirmed heel strikes, ignore fsm_state
  stride_rel_tol: 0.3       # stride farther than this from the block median: implausible
  outlier_z: 3.5            # robust z-score of a within-block outlier
  min_cycles_for_outliers: 8

build_references:
  source: bundled           # or the root of the published Moreira 2021 ASCII tree
  moreira_participants: "1" # comma-separated participant numbers of that tree
  speed_far_kmh: 0.25       # warn when the nearest reference speed is farther than this

build_transitions:
  min_cycles_per_block: 5   # blocks with fewer valid cycles are left out of the transitions
  max_share_ratio: 3.0      # warn when a block's share of the pseudo-transitions exceeds this x the median's

train:                      # the baseline of Table 7.1 (OPI settings of Table 6.2)
  gamma: 0.9
  n_iterations: 30
  tol: 0.0001
  lambda_h: 0.5
  alpha: 0.5
  feature_weights: uniform  # or six comma-separated weights w_1..w_6
  R_a_per_dim_scale: "1,1,1"  # scales on (d_plant, theta_trig, tau_lim)
  sdp_eps: 1.0e-06
  lambda_reg: 0.0
  cost_shift_margin: 0.001
  use_bias: true
  reward_on: next           # design decision 1 ("current": U(x_k, u_k) of block k)
  state_scaling: max_abs    # design decision 2 ("minmax": Section 6.4)
  state: features           # what Q sees: features (the thesis), features+parameters, parameters, post_decision, features+post_decision
  step_limit: 0.0           # trust region |a_i| <= step_limit x half range (0: off, the thesis)
  small_dataset_transitions: 15  # Figure B.2: the first campaign's size

default_opi:                # the project's default OPI configuration (learn.config.DEFAULT_OPI; docs/decisions.md 10), the train section's fields
  gamma: 0.9
  n_iterations: 30
  tol: 0.0001
  lambda_h: 0.5
  alpha: 0.5
  feature_weights: uniform
  R_a_per_dim_scale: "0,0,0"  # no action cost: a post-decision Q cannot represent one (the truth's J has none)
  sdp_eps: 1.0e-06
  lambda_reg: 0.0
  cost_shift_margin: 0.001
  use_bias: true
  reward_on: next
  state_scaling: max_abs
  state: post_decision      # Q of the post-decision parameters p + a (not the gait features)
  step_limit: 0.5           # trust region: |a_i| <= 0.5 x half range (a quarter of the range) per block

validate:
  cv_folds: 5               # grouped by real transition (design decision 6)
  sensitivity_rel: 0.02     # perturbation sd / feature sd (design decision 7)
  saturation_tol: 1.0e-06   # normalised distance to a bound that counts as saturated
  seed: 20240601
  floor_factor: 10.0        # failure check 1: floored when lambda_min(S_aa) <= factor * sdp_eps
  support_tol: 0.02         # failure check 2: share of the range beyond the visited min/max
  support_share: 0.1        # failure check 2: flagged above this share of states off the support
  bootstrap_resamples: 20   # failure check 3: B, OPI trainings on bootstrap resamples
  bootstrap_width: 0.25     # failure check 3: flagged above this median 5-95 % width / range
  oscillation_steps: 10     # failure check 4: greedy steps on the data's dynamics per block
  oscillation_amplitude: 0.25  # failure check 4: a reversal's step exceeds this share of the range
  oscillation_share: 0.1    # failure check 4: flagged above this share of reversing steps
  settle_tol: 0.02          # failure check 4: settled when the last step is within this share

ablations:                  # Table 7.1, one factor at a time from the `train` baseline;
  feature_weights: inverse_variance   # values separated by ';'
  R_a_per_dim_scale: "1,1,5;1,3,5;1,5,5"
  gamma: "0.80;0.85;0.95"
  lambda_reg: "1e-5;1e-4;1e-3;1e-2;1e-1;1;10"
  lambda_h: "0;0.25;0.75;1"
  alpha: "0;0.25;0.75;1"

retain:
  min_gain: 0.05            # adopt a value only if a principal diagnostic improves by 5 % ...
  tolerance: 0.02           # ... and none of them, nor relative RMSE or overfit ratio, worsens by 2 %

report:
  band_from_iteration: 5      # ||dS||_F band measured from this iteration on (Appendix B.2)

closed_loop:                # the closed-loop study on the virtual cohort (stages cohort, closed_loop@strategy, dataset_size, compare)
  participants: 20          # cohort size (member 0 is VP01)
  seeds: 3                  # repetitions per participant and strategy
  budget: 50                # walking blocks per episode, the same for every strategy
  cohort_seed: 20260101     # sim.cohort.make_cohort
  seed: 20261214            # root of every SeedSequence (environment noise per participant/seed/block; strategies)
  threshold: 0.05           # normalised regret counted as tuned
  lambda_h: 0.5             # the objective J every strategy maximises and the truth scores ...
  alpha: 0.5                # ... (the thesis baseline of the train section; no action cost)
  feature_weights: uniform
  thesis_opi_exploration: 25  # random protocol blocks before the single training run (train-section OPI)
  iterated_opi_exploration: 10  # first training run after this many blocks ...
  iterated_opi_every: 10    # ... then retrained on every block so far each this many blocks
  default_opi_exploration: 10  # default OPI (the default_opi section's configuration): protocol blocks before its first training run ...
  default_opi_every: 3      # ... then retrained on every block so far each this many blocks
  deployment_exploration: 52  # stage deployment (issue 14's acceptance protocol): protocol blocks before OPI trains ...
  deployment_blocks: 20     # ... then deployed blocks; GP-BO walks the same total
  gp_bo_initial: 5          # uniform random blocks before the GP proposes
  gp_bo_xi: 0.01            # Expected-Improvement margin
  gp_bo_candidates: 3000    # random candidates the acquisition is maximised over
  cma_sigma0: 0.3           # CMA-ES initial step (share of each parameter's range)
  cma_popsize: 0            # 0: pycma's default (7 for 3 parameters)
  dataset_sizes: "10,15,25,52,100,200"  # K of the dataset-size study
  dataset_deployed: 10      # greedy blocks deployed after offline training
  dataset_seeds: 1          # seeds per participant of the dataset-size study
  interval: 0.9             # bootstrap interval level over participants
  n_boot: 2000              # bootstrap resamples
  scheduler: ""             # Dask scheduler address; "" uses DASK_SCHEDULER_ADDRESS, else a LocalCluster
  workers: 2                # LocalCluster worker processes (0: in-process, no Dask)
  chunk: 30                 # (participant, seed) episodes per Dask task, walked in one batch

calibration:                # stage calibration: the clinic's intervals against the virtual cohort's truth; its factors calibrate them (ensemble size, seed, level: the clinic section)
  participants: 20          # members of the closed_loop cohort (its cohort_seed; member 0 is VP01), each walking the deployment protocol on closed_loop.seed's streams
  seeds: 1                  # walked protocols per member
  workers: 2                # processes (0: this one)
  split_seed: 0             # the halves of the cohort of the out-of-sample check

clinic:                     # elsa-hitl recommend / card: the deployed model's (default_opi) bootstrap ensemble
  resamples: 30             # block-bootstrap refits of the default OPI and of its gamma = 0 reward model (the calibration's ensemble size)
  seed: 20240601
  level: 0.9                # coverage of the interval of each recommended parameter
  support_distance: 2.0     # warn when the next parameters lie farther than this (data spacings) from every walked block

participants:               # stage participant@<id>: each one's own default-OPI model, validation and recommendation (a book page each); `elsa-hitl add FOLDER` adds a lab's folder
  VP01: data/raw/VP01       # the default participant (the acquire stage's folder); a lab's folder: absolute, or relative to the project
