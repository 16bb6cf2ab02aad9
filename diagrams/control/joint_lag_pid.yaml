# A joint driven through a first-order actuator lag, under PID control:
#     tau qddot + qdot = u          (the joint speed follows the command u with lag tau),
#     u = Kp e + Ki integral e dt + Kd N s/(s + N) e,   e = q_d - q.
# With the joint G(s) = 1/(s (tau s + 1)) and the PID C(s), the loop is linear:
#     q = C G / (1 + C G) q_d,
# its poles the roots of s^2 (tau s + 1)(s + N) + Kp s (s + N) + Ki (s + N) + Kd N s^2:
# -16.0, -3.94 ± 2.55i and -1.14 for these gains, so q -> q_d with no steady-state error
# (two integrators in the loop: none on a ramp either).
title: A joint with actuator lag under PID control
description: u = PID(q_d - q), tau qddot + qdot = u

parameters:
  tau: 0.2
  Kp: 5.0
  Ki: 4.0
  Kd: 0.5
  N: 20.0

simulation: {t_final: 8.0, dt: 0.001, solver: rk4}

blocks:
  setpoint: {type: Step, time: 0.0, after: 1.0, label: q_d}
  error:    {type: Sum, signs: "+-", label: e}
  pid:      {type: PID, Kp: Kp, Ki: Ki, Kd: Kd, N: N, label: u}
  actuator: {type: TransferFunction, num: [1.0], den: [tau, 1.0], label: q_dot}
  joint:    {type: Integrator, x0: 0.0, label: q}
  scope:    {type: Scope, n: 2}

wires:
  - setpoint -> error.in1
  - joint -> error.in2
  - error -> pid
  - pid -> actuator
  - actuator -> joint
  - setpoint -> scope.in1
  - joint -> scope.in2
