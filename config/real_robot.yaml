# A profile for a real differential-drive robot (README "On your robot"):
#   bringup --no-plant --config config/real_robot.yaml
# realtime, control at 50 Hz (scenario.dt_control 0.02; the controller answers each
# odometry message, so publish /odom at 50 Hz or more), a 1 m circle (radius
# v_d / w_d = 0.5 m) at 0.3 m/s, and command limits a small robot can follow.
# scenario.anchor robot: the circle starts wherever the robot stands (its first odometry
# pose), turned with its heading, and bends to its left: leave room for a 1 m circle there.
#
# Gains: tuned by our own PSO at this rate, within these limits, on the nominal small
# robot below (a TurtleBot3-like base: track 0.16 m, wheels 0.033 m, 1 kg, a velocity
# loop of 0.1 s, dynamics.k_v = k_w = 10 1/s, a command latency of 40 ms, plant.delay),
# starting at rest where the circle starts:
#   diffbot tune --config config/real_robot.yaml --strategy interception --controller fosmc \
#       --bounds g1=0:2.15 g2=0:20 T_h=0.05:1.5 --seed 1
# (g1 <= phi v_d / (lag_stop - lag_slow) = 0.5 x 0.3 / 0.07 = 2.15 keeps the time scaling's
# bound on the command after a release, README "A held robot")
# gave g1 = 2.15 (its bound), g2 = 2.124, T_h = 1.5 (J_ITSE 0.00077, T_c 0.28 s, with
# the time scaling below, which the simulator applies as the robot does (issue 21 item 4);
# on the clock, scenario.lag_slow 0: J 0.0043, T_c 1.14 s; with a 60 ms latency J 0.0011
# scaled, 0.0071 on the clock), tuned for the curvature-keeping saturation
# (limits.saturation: curvature); the gains tuned before the simulator scaled time, 2.025,
# 1.648, give J 0.00084 here; the paper's gains, tuned for its 4 m/s robot at 1 kHz, chatter
# here: J 61 scaled (70 and 0.39 m off the path on the clock). The
# robot and dynamics values only matter to the simulated plant (bringup without
# --no-plant); x0, y0, theta0 are the simulated robot's start, where the circle starts too.
# For your own robot: record, identify and tune (README "On your robot"): diffbot identify
# starts from this file, with your driver's plant, rate, limits and a circle it can drive.
/**:
  ros__parameters:
    robot: {L: 0.08, R: 0.033, m: 1.0, I: 0.005, d: 0.0, I_w: 0.0, m_c: 0.8}
    scenario:
      trajectory: circle
      v_d: 0.3
      w_d: 0.6
      anchor: robot
      ref_x0: 0.0
      ref_y0: 0.0
      ref_theta0: 0.0
      x0: 0.0
      y0: 0.0
      theta0: 0.0
      duration: 12.0
      dt_control: 0.02
      dt_plant: 0.001
      # realtime time scaling (README "Standing controller"): the circle slows once it leads
      # the robot by 5 mm along its heading and waits 75 mm ahead, so a robot that is held
      # or starts late resumes along the circle at its speed instead of racing to catch up.
      # v_d / (lag_stop - lag_slow) = 4.3 1/s is above FOSMC's feedback on x_e here
      # (g1 / phi = 4.05 1/s); the offline simulator (diffbot tune) ignores it.
      lag_slow: 0.005
      lag_stop: 0.075
    strategy: {name: interception, horizon: 1.5, prediction: tangent}
    controller: {name: fosmc}
    fosmc:
      gains:
        interception: [2.15, 2.1241172612273744]
    limits: {v_max: 0.5, w_max: 2.0, a_max: 1.0, alpha_max: 4.0}
    dynamics: {k_v: 10.0, k_w: 10.0}
    plant: {delay: 0.04}
    perturbation: {enabled: false}
    ros:
      mode: realtime
      # the control chain under SCHED_FIFO 50, as ros2_control's controller_manager runs its
      # loop (the recorder at normal priority; README "The robot's loop"); a user who may not
      # (no CAP_SYS_NICE, `ulimit -r` 0) gets one warning and normal scheduling
      rt_priority: 50
      cmd_vel_stamped: true
      input_timeout: 0.2
      stale_zero_duration: 1.0
