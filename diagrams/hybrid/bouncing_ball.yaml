# A ball dropped from h0 bounces on the ground (restitution e): the velocity integrator is
# reset where the position falls through 0, to -e times the velocity just before.
#     h(t) = h0 - g t^2 / 2 until t_1 = sqrt(2 h0 / g), then between bounces
#     t_(k+1) = t_k + 2 e^k sqrt(2 g h0) / g,  h(t) = v_k (t - t_k) - g (t - t_k)^2 / 2,
#     v_k = e^k sqrt(2 g h0), the speed after bounce k.
title: Bouncing ball
description: "h'' = -g; at h = 0 falling, h' := -e h'"

parameters: {g: 9.81, e: 0.9, h0: 1.0}

simulation: {t_final: 6.0, dt: 0.001, solver: rk4}

blocks:
  gravity:  {type: Constant, value: -g}
  velocity: {type: Integrator, x0: 0.0, reset: falling, reset_value: external}
  rebound:  {type: Gain, gain: -e}
  position: {type: Integrator, x0: h0}

wires:
  - gravity -> velocity.in
  - position -> velocity.reset
  - velocity -> rebound
  - rebound -> velocity.reset_value
  - velocity -> position
