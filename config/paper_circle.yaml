# The paper's scenario (section 4): circle (29) with v_d = 4 m/s, w_d = 1 rad/s, robot
# parameters of Table 1, controller constants of Table 2, and as starting gains the
# paper's PSO results of Tables 3-4.  Read by the nodes (--ros-args --params-file), by
# bringup --config and by every diffbot command.  Units: SI (see README parameter table).
# ros.mode lockstep: the simulation owns time (a file diffbot tune writes from this one
# keeps it, so bringup --config runs that file as a lockstep simulation too).
/**:
  ros__parameters:
    robot: {L: 0.15, R: 0.03, m: 4.5, I: 3.0, d: 0.0, I_w: 0.0, m_c: 4.5}
    scenario:
      trajectory: circle
      v_d: 4.0
      w_d: 1.0
      ref_x0: 4.0
      ref_y0: 0.0
      ref_theta0: 1.5707963267948966
      x0: 6.0
      y0: 2.0
      theta0: 3.141592653589793
      duration: 10.0
      dt_control: 0.001
      dt_plant: 0.001
    strategy: {name: interception, horizon: 0.3, prediction: tangent}
    controller: {name: fosmc}
    fosmc:
      phi: 0.5
      lambda1: 1.0
      lambda2: 6.0
      lambda3: 1.0
      gains:
        reference: [32.5166, 44.9584]
        line_of_sight: [0.9444, 82.9444]
        interception: [13.1741, 32.7398]
    hptc: {gamma1: 0.01, gamma2: 0.01, t_p: 0.001, phi: 0.2, gains: [43.514, 92.6234]}
    perturbation:
      enabled: true
      t_start: 3.0
      t_end: 4.0
      v_amp: 4.0
      v_freq: 2.0
      v_phase: -3.141592653589793
      w_amp: 3.0
      w_freq: 1.0
      w_phase: -3.141592653589793
    ros: {mode: lockstep}
