# Points of every exercise of the book, for nbgrader (book/grading.py, book/INSTRUCTORS.md).
# notebook stem -> exercise -> points. An exercise is named by the first function its solution
# cell defines (the cell with "### BEGIN SOLUTION"); its graded cell is the next cell that calls
# check(<that name>, ...). `python book/grading.py mark` writes these into the solution
# notebooks' cell metadata and fails if this file and the notebooks disagree.
01_problem:
  point_penalty: 3
  alpha_for_inflection: 3
02_lqr:
  lqr_backward: 4
  stationary_lqr: 3
03_linear_gaussian:
  forward_marginals: 3
  trajectory_kl: 4
  max_mean_shift: 2
04_kl_update:
  neg_log_prob_cost: 3
  dual_search: 4
05_dynamics:
  e_step: 2
  m_step: 3
  moment_match: 2
  fit_with_prior: 4
06_trajopt:
  expand_cost: 2
  point_derivatives: 2
  iterate: 4
07_adaptive:
  next_epsilon: 2
  next_sample_count: 2
  sqrt_law_epsilon: 2
08_neural_networks:
  backprop: 4
  weighted_loss_and_grad: 2
  rewhiten: 2
09_gps:
  policy_step: 4
  policy_kl: 3
  linearize: 2
  gps_iteration: 4
10_arm:
  design_start_gains: 4
11_arm_tasks:
  waypoint_targets: 2
  action_kl: 2
12_robustness:
  capture_offset: 2
13_arm_policies:
  block_sensitivity: 3
14_claims:
  relative_error: 3
  predict: 2
  quadratic_weight: 2
15_beyond:
  covariance_step: 4
  my_task: 6
  task_report: 4
  my_study: 1
  ablation_report: 7
  my_observation: 3
  input_report: 5
