"""Named sets of actuator and command limits for ``diffbot reproduce --limits NAME``.

The paper's plant has none (``none``: today's defaults).  ``realistic`` gives the
robot of Table 1 (m = 4.5 kg, wheel radius R = 0.03 m, half track L = 0.15 m, and the
paper's I = 3 kg m^2, kept although it is large for that size) limits that such a robot's
drive could have, each derived from a physical bound:

- wheel torque: traction.  The wheels cannot pass more than mu m g R / 2 per wheel to the
  floor; with rubber on a hard floor mu ~ 0.9: 0.9 * 4.5 * 9.81 * 0.03 / 2 = 0.6 N m.
  (This bounds the turn rate hard: with I = 3 kg m^2 the robot turns at most
  2 * 0.6 * (L / R) / I = 2 rad/s^2.)
- wheel speed: the scenario needs 133 rad/s (4 m/s on 3 cm wheels, 1,270 rpm); a small
  geared DC motor of ~1,500 rpm at the wheel gives 160 rad/s (20 % margin).
- commanded speed: v_max = R * 160 rad/s = 4.8 m/s; w_max = 8 rad/s (a quarter of the
  pure-rotation wheel-speed bound R * 160 / L = 32 rad/s, keeping wheel speed for v).
- commanded acceleration: the floor gives at most mu g = 8.8 m/s^2 (a_max) and, turning
  in place, the same at each wheel rim: alpha_max = mu g / L = 59 rad/s^2.
"""
from __future__ import annotations

LIMIT_SETS = {
    'none': {},
    'realistic': {
        'dynamics.tau_max': 0.6,
        'dynamics.wheel_speed_max': 160.0,
        'limits.v_max': 4.8,
        'limits.w_max': 8.0,
        'limits.a_max': 8.8,
        'limits.alpha_max': 59.0,
        # the set's documented figures were made with each axis clipped alone (before the
        # curvature-keeping default of limits.saturation): kept so they stay reproducible
        'limits.saturation': 'per_axis',
    },
}
