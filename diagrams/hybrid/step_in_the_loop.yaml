# bdsim's eg1: unity feedback of a gain 10 around the lag 0.5/(2s + 1), a unit step at ts.
# The closed loop is 5/(2s + 6):
#     y(t) = 5/6 (1 - e^(-3 (t - ts))) for t >= ts, 0 before.
# The Step's time is a breakpoint: no step of the solver straddles it, so RK4 stays
# fourth-order (1e-13 at dt = 1 ms) whether ts is on the dt grid or not (ts: 1.0005).
title: Step in the loop (bdsim eg1)
description: "y = G/(1 + G) step, G = 10 * 0.5/(2s + 1)"

parameters: {ts: 1.0}

simulation: {t_final: 5.0, dt: 0.001, solver: rk4}

blocks:
  step:   {type: Step, time: ts}
  error:  {type: Sum, signs: "+-"}
  gain:   {type: Gain, gain: 10}
  plant:  {type: TransferFunction, num: [0.5], den: [2, 1]}
  scope:  {type: Scope, n: 2}

wires:
  - step -> error.in1
  - plant -> error.in2
  - error -> gain
  - gain -> plant
  - step -> scope.in1
  - plant -> scope.in2
