# Relay feedback around an integrator: x' = -r, r = +1 once x rises to a, -1 once it falls
# to -a. From x(0) = 0 with the relay off (r = -1), x climbs at slope 1 to a, then falls to
# -a, and so on: the exact triangle wave of amplitude a and period 4a,
#     x(t) = t for t < a, then |((t - a) mod 4a) - 2a| - a,
# the relay switching at t = a, 3a, 5a, ...
title: Relay oscillator
description: "x' = -relay(x): a triangle wave between -a and a, period 4a"

parameters: {a: 0.5}

simulation: {t_final: 5.0, dt: 0.001, solver: rk4}

blocks:
  relay:    {type: Relay, on: a, off: -a, on_value: 1.0, off_value: -1.0}
  negate:   {type: Gain, gain: -1}
  x:        {type: Integrator, x0: 0.0}

wires:
  - x -> relay
  - relay -> negate
  - negate -> x
