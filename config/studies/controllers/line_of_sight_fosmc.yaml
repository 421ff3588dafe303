# line_of_sight+fosmc tuned by python -m diffbot_interception.studies.tune_combos config/studies/controllers.yaml
# PSO: swarm 12, at most 15 iterations, stall 20, seed 0; 192 simulations in 2.7 s
# cost J_path on figure_eight.csv (the base's conditions and noise seed); bounds g1=0:100 g2=0:100
# J_path 4.822e+04 -> 26.46 m^2 s^2; J_ITSE own 656.8 -> 1152, pose 2513 -> 968.7
/**:
  ros__parameters:
    robot:
      L: 0.08
      R: 0.033
      m: 1.0
      I: 0.005
      d: 0.0
      I_w: 0.0
      m_c: 0.8
    plant:
      mass_scale: 1.0
      inertia_scale: 1.0
      model: velocity_lag
      tau_v: 0.1
      tau_w: 0.1
      k_v: 1.0
      k_w: 0.7
      delay: 0.05
      v_max: 0.6
      w_max: 2.5
      a_max: 2.0
      alpha_max: 8.0
    sensing:
      noise_xy: 0.003
      noise_theta: 0.005
      seed: 0
      odom_every: 1
      control_delay: 0
    scenario:
      trajectory: path
      anchor: robot
      v_d: 0.3
      w_d: 1.0
      ref_x0: 4.0
      ref_y0: 0.0
      ref_theta0: 1.5707963267948966
      eight_size: 4.0
      x0: 0.0
      y0: 0.0
      theta0: 0.0
      duration: 45.0
      dt_control: 0.02
      dt_plant: 0.002
      lag_slow: 0.0
      lag_stop: 0.1
    path:
      topic: plan
      file: ../../paths/figure_eight.csv
      max_lateral_accel: 0.5
      max_accel: 0.5
      max_yaw_rate: 1.0
      goal_tolerance: 0.05
    navigation:
      standing: false
      log_file: ''
      xy_goal_tolerance: 0.1
      yaw_goal_tolerance: 0.25
      required_movement_radius: 0.5
      movement_time_allowance: 10.0
      max_tracking_error: 1.0
      feedback_rate: 10.0
      global_frame: map
      localization_topic: amcl_pose
      localization_max_age: 0.0
      odom_timeout: 1.0
      odom_jump: 0.5
    strategy:
      name: line_of_sight
      horizon: 1.5
      aim_radius: 0.01
      prediction: tangent
    controller:
      name: fosmc
      ki_v: 0.0
      ki_w: 0.0
      ki_y: 1.0
      i_max_v: 0.5
      i_max_w: 1.0
    fosmc:
      phi: 0.5
      lambda1: 1.0
      lambda2: 6.0
      lambda3: 1.0
      singularity_floor: 0.05
      lambda2_schedule: constant
      gains:
        reference:
        - 32.5166
        - 44.9584
        line_of_sight:
        - 23.394455264765877
        - 31.74346913606441
        interception:
        - 2.024692666552983
        - 1.647885861569628
    hptc:
      gamma1: 0.01
      gamma2: 0.01
      t_p: 0.001
      eps_x: 0.01
      eps_t: 0.001
      phi: 0.2
      gains:
      - 43.514
      - 92.6234
    kanayama:
      k_x: 5.0
      k_y: 10.0
      k_theta: 4.0
    rpp:
      desired_linear_vel: 0.5
      lookahead_dist: 0.6
      min_lookahead_dist: 0.3
      max_lookahead_dist: 0.9
      lookahead_time: 1.5
      use_velocity_scaled_lookahead_dist: false
      use_regulated_linear_velocity_scaling: true
      regulated_linear_scaling_min_radius: 0.9
      regulated_linear_scaling_min_speed: 0.25
      approach_velocity_scaling_dist: 0.6
      min_approach_linear_velocity: 0.05
      use_fixed_curvature_lookahead: false
      curvature_lookahead_dist: 0.6
      use_rotate_to_heading: true
      rotate_to_heading_min_angle: 0.785
      rotate_to_heading_angular_vel: 1.8
      max_angular_accel: 3.2
      max_robot_pose_search_dist: 1.5
      local_extent: 1.5
      xy_goal_tolerance: 0.25
      yaw_goal_tolerance: 0.25
    graceful:
      k_phi: 2.0
      k_delta: 1.0
      beta: 0.4
      lambda: 2.0
      v_linear_min: 0.1
      v_linear_max: 0.5
      v_angular_max: 1.0
      v_angular_min_in_place: 0.25
      slowdown_radius: 1.5
      min_lookahead: 0.25
      max_lookahead: 1.0
      initial_rotation: true
      initial_rotation_tolerance: 0.75
      prefer_final_rotation: true
      rotation_scaling_factor: 0.5
      max_robot_pose_search_dist: 1.5
      local_extent: 1.5
      xy_goal_tolerance: 0.25
      yaw_goal_tolerance: 0.25
    mppi:
      batch_size: 1000
      time_steps: 56
      model_dt: 0.05
      iteration_count: 1
      temperature: 0.3
      gamma: 0.015
      vx_std: 0.2
      wz_std: 0.4
      vx_max: 0.5
      vx_min: -0.35
      wz_max: 1.9
      ax_max: 3.0
      ax_min: -3.0
      az_max: 3.5
      regenerate_noises: false
      shift_control_sequence: true
      prune_distance: 1.5
      max_robot_pose_search_dist: 1.5
      PathFollowCritic:
        cost_weight: 5.0
        cost_power: 1
        offset_from_furthest: 6
        threshold_to_consider: 1.4
      PathAngleCritic:
        cost_weight: 2.2
        cost_power: 1
        offset_from_furthest: 4
        threshold_to_consider: 0.5
        max_angle_to_furthest: 0.785398
        mode: 0
      GoalCritic:
        cost_weight: 5.0
        cost_power: 1
        threshold_to_consider: 1.4
      PathAlignCritic:
        enabled: false
        cost_weight: 10.0
        cost_power: 1
        offset_from_furthest: 20
        trajectory_point_step: 4
        threshold_to_consider: 0.5
        use_path_orientations: false
      xy_goal_tolerance: 0.25
      yaw_goal_tolerance: 0.25
      model_tau_v: 0.0
      model_tau_w: 0.0
      model_delay: 0.0
    limits:
      v_max: 0.5
      w_max: 2.0
      a_max: 1.0
      alpha_max: 4.0
      v_reverse_max: .nan
      decel_max: .nan
      alpha_decel_max: .nan
      saturation: curvature
      gain_v: 1.0
      gain_w: 1.0
    dynamics:
      k_v: 50.0
      k_w: 50.0
      tau_max: .nan
      wheel_speed_max: .nan
    perturbation:
      enabled: false
      t_start: 3.0
      t_end: 4.0
      v_amp: 4.0
      v_freq: 2.0
      v_phase: -3.141592653589793
      w_amp: 3.0
      w_freq: 1.0
      w_phase: -3.141592653589793
      torque_amp: 0.0
      torque_freq: 0.0
    metrics:
      eps_c: 0.05
      progress_weight: 1.0
    ros:
      mode: realtime
      cmd_vel_stamped: true
      input_timeout: 0.2
      stale_zero_duration: 1.0
      stamp_tolerance: 0.5
      cmd_vel_timeout: 0.5
      odom_rate: 0.0
      lockstep_resend: 0.5
      lockstep_stall_timeout: 10.0
      wait_for_subscribers: 0
      start_time: 0.0
      odom_frame: odom
      base_frame: base_link
      viz_rate: 20.0
      footprint:
      - 0.3
      - 0.3
    recorder:
      compression: zstd
      chunk_size: 65536
      max_bag_size: 0
      max_bag_duration: 0.0
      max_files: 0
      max_total_size: 17179869184
      min_free_space: 67108864
      flush_period: 1.0
      discovery_period: 0.2
