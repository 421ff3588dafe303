# The controller benchmark (issue 24 item 2): the paper's strategies on FOSMC and Kanayama
# against Nav2's path followers (Regulated Pure Pursuit, Graceful, MPPI) on the robot of
# config/benchmark_robot.yaml (profile limits, 50 Hz, velocity lag 0.1 s with a command delay,
# a yaw gain below one the controllers are not told, odometry noise), on four paths.
# Every combo runs with its own tuned params (config:), all tuned with the same PSO budget on
# J_path over the figure-eight at the base's conditions:
#   python -m diffbot_interception.studies.tune_combos config/studies/controllers.yaml
# then:
#   diffbot study config/studies/controllers.yaml --out runs/controllers
# Each sample draws the odometry noise seed, the yaw gain and the command delay; every combo
# sees the same draws (paired).  HPTC is left out: the paper's baseline, not a controller
# robots run, and its five gains would take the same budget as the others for a law whose
# prescribed time t_p is about the start, not a 45 s path.
base: ../benchmark_robot.yaml
combos:
  - {strategy: interception, controller: fosmc, config: controllers/interception_fosmc.yaml}
  - {strategy: line_of_sight, controller: fosmc, config: controllers/line_of_sight_fosmc.yaml}
  - {strategy: reference, controller: fosmc, config: controllers/reference_fosmc.yaml}
  - {strategy: interception, controller: kanayama, config: controllers/interception_kanayama.yaml}
  - {strategy: reference, controller: kanayama, config: controllers/reference_kanayama.yaml}
  - {controller: rpp, config: controllers/rpp.yaml}
  - {controller: graceful, config: controllers/graceful.yaml}
  - {controller: mppi, config: controllers/mppi.yaml}
samples: 16
seed: 24
vary:
  path.file: {grid: [../paths/circle.csv, ../paths/figure_eight.csv, ../paths/rounded_rectangle.csv,
                     ../paths/planner_corners.csv]}
  plant.k_w: {uniform: [0.55, 0.85]}
  plant.delay: {uniform: [0.03, 0.07]}
chunk: 16
report:
  measures: [path_error_mean, path_error_p95, path_error_max, time_to_goal, w_total_variation,
             energy_total, saturation_time, J_itse_pose]
  compare:
    combo: interception+fosmc
    against: [line_of_sight+fosmc, reference+fosmc, interception+kanayama, reference+kanayama,
              rpp, graceful, mppi]
    metrics: [path_error_mean, path_error_p95, path_error_max, time_to_goal]
