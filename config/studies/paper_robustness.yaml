# The paper's four combinations (Tables 3-5), each with the paper's gains, judged again
# over what the paper holds fixed: the perturbation's amplitudes, phases and window, a
# mass and inertia mismatch between the plant and the dynamic controller's model, and
# the inner velocity-loop gains k_v, k_w (the paper gives none; they decide the winner).
#   diffbot study config/studies/paper_robustness.yaml --out runs/paper_robustness
base: ../paper_circle.yaml
combos:
  - {strategy: reference, controller: fosmc}
  - {strategy: line_of_sight, controller: fosmc}
  - {strategy: interception, controller: fosmc}
  - {strategy: reference, controller: hptc}
samples: 250
seed: 12
vary:
  perturbation.v_amp: {uniform: [0.0, 6.0]}              # paper: 4 m/s
  perturbation.w_amp: {uniform: [0.0, 4.5]}              # paper: 3 rad/s
  perturbation.v_phase: {uniform: [-3.14159, 3.14159]}   # paper: -pi
  perturbation.w_phase: {uniform: [-3.14159, 3.14159]}   # paper: -pi
  perturbation.t_start: {uniform: [2.0, 5.0]}            # paper: window [3, 4) s
  perturbation.t_end: {uniform: [5.0, 6.0]}
  plant.mass_scale: {uniform: [0.8, 1.25]}               # true m, m_c / nominal
  plant.inertia_scale: {uniform: [0.8, 1.25]}            # true I, I_w / nominal
  dynamics.k_v: {grid: [35, 50, 100, 200]}               # default 50 1/s
  dynamics.k_w: {grid: [35, 50, 100, 200]}
chunk: 250
