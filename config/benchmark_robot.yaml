# The controller benchmark's robot (issue 24; config/studies/controllers.yaml): the robot
# profile of config/real_robot.yaml (its limits, 50 Hz loop) on a driver unlike the paper's
# torque model: a velocity lag (tau 0.1 s) with a 50 ms command delay, a skid-steer-like yaw
# gain below one (the robot turns at 0.7 of its command, and the controllers are not told),
# saturation at what the motors give, and noisy odometry.  The reference is a waypoints path
# (the study varies path.file) timed at the profile's speed, anchored at the robot's pose.
#   diffbot simulate --config config/benchmark_robot.yaml --path config/paths/figure_eight.csv
/**:
  ros__parameters:
    robot: {L: 0.08, R: 0.033, m: 1.0, I: 0.005, d: 0.0, I_w: 0.0, m_c: 0.8}
    scenario:
      trajectory: path
      v_d: 0.3
      anchor: robot
      x0: 0.0
      y0: 0.0
      theta0: 0.0
      duration: 45.0
      dt_control: 0.02
      dt_plant: 0.002
    path: {file: paths/circle.csv, max_lateral_accel: 0.5, max_accel: 0.5, max_yaw_rate: 1.0,
           goal_tolerance: 0.05}
    strategy: {name: interception, horizon: 1.5, prediction: tangent}
    controller: {name: fosmc}
    fosmc:
      gains:
        interception: [2.024692666552983, 1.647885861569628]
    limits: {v_max: 0.5, w_max: 2.0, a_max: 1.0, alpha_max: 4.0}
    plant: {model: velocity_lag, tau_v: 0.1, tau_w: 0.1, delay: 0.05, k_v: 1.0, k_w: 0.7,
            v_max: 0.6, w_max: 2.5, a_max: 2.0, alpha_max: 8.0}
    sensing: {noise_xy: 0.003, noise_theta: 0.005}
    perturbation: {enabled: false}
    ros: {mode: realtime}
