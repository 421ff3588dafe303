# One parameter at a time around the paper's scenario (config/paper_circle.yaml), each
# over 100 draws of the perturbation amplitudes (paper: 4 m/s, 3 rad/s):
# the velocity-loop gain k_v, the interception horizon T_h (acts on theta_TVR only), the
# FOSMC boundary layer phi (FOSMC combos; HPTC has its own hptc.phi), the convergence band
# eps_c (T_c only) and the control period (plant step 1 ms).
#   diffbot study config/studies/sensitivity.yaml --out runs/sensitivity
base: ../paper_circle.yaml
combos:
  - {strategy: reference, controller: fosmc}
  - {strategy: line_of_sight, controller: fosmc}
  - {strategy: interception, controller: fosmc}
  - {strategy: reference, controller: hptc}
samples: 100
seed: 21
design: one_at_a_time
vary:
  perturbation.v_amp: {uniform: [2.0, 6.0]}
  perturbation.w_amp: {uniform: [1.5, 4.5]}
  dynamics.k_v: {grid: [20, 35, 50, 100, 200]}
  strategy.horizon: {grid: [0.1, 0.2, 0.3, 0.5, 0.8]}
  fosmc.phi: {grid: [0.1, 0.25, 0.5, 1.0]}
  metrics.eps_c: {grid: [0.02, 0.05, 0.1]}
  scenario.dt_control: {grid: [0.001, 0.002, 0.005, 0.01]}
chunk: 250
