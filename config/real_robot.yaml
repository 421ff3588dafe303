# A profile for a real differential-drive robot (README "On your robot"):
#   bringup --no-plant --config config/real_robot.yaml
# realtime, control at 50 Hz (scenario.dt_control 0.02; the controller answers each
# odometry message, so publish /odom at 50 Hz or more), a 1 m circle (radius
# v_d / w_d = 0.5 m) at 0.3 m/s, and command limits a small robot can follow.
# The reference starts at (ref_x0, ref_y0, ref_theta0) = (0, 0, 0) in the odom frame,
# where a driver's odometry starts: start the driver just before bringup, with room for
# a 1 m circle to the robot's left.
# TODO(issue 10 item 4): once `scenario.anchor: robot` lands, set it here so that the
# circle starts wherever the robot stands, turned with its heading.
#
# Gains: tuned by our own PSO at this rate, within these limits, on the nominal small
# robot below (a TurtleBot3-like base: track 0.16 m, wheels 0.033 m, 1 kg, a velocity
# loop of 0.1 s, dynamics.k_v = k_w = 10 1/s), starting 0.1 m off the reference:
#   diffbot tune --config config/real_robot.yaml --strategy interception --controller fosmc \
#       --bounds g1=0:20 g2=0:20 T_h=0.05:1.5 --seed 1
# gave g1 = 5.834, g2 = 0.0934, T_h = 1.245 (J_ITSE 0.0210, T_c 1.86 s; the paper's gains,
# tuned for its 4 m/s robot at 1 kHz, diverge here: J 146.9). The robot and dynamics
# values only matter to the simulated plant (bringup without --no-plant); x0, y0, theta0
# are the simulated robot's start.
/**:
  ros__parameters:
    robot: {L: 0.08, R: 0.033, m: 1.0, I: 0.005, d: 0.0, I_w: 0.0, m_c: 0.8}
    scenario:
      trajectory: circle
      v_d: 0.3
      w_d: 0.6
      ref_x0: 0.0
      ref_y0: 0.0
      ref_theta0: 0.0
      x0: -0.1
      y0: -0.1
      theta0: 0.3
      duration: 12.0
      dt_control: 0.02
      dt_plant: 0.001
    strategy: {name: interception, horizon: 1.2448292705908428, prediction: tangent}
    controller: {name: fosmc}
    fosmc:
      gains:
        interception: [5.8335905814472335, 0.09341604067514464]
    limits: {v_max: 0.5, w_max: 2.0, a_max: 1.0, alpha_max: 4.0}
    dynamics: {k_v: 10.0, k_w: 10.0}
    perturbation: {enabled: false}
    ros:
      mode: realtime
      cmd_vel_stamped: true
      input_timeout: 0.2
      stale_zero_duration: 1.0
