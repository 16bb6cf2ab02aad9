# Joint-space proportional-integral control:
#     qdot = Kp (q_d - q) + Ki integral (q_d - q) dt
# On a ramp q_d(t) = q_d(0) + v t, starting on it, z = integral e obeys
# z'' + Kp z' + Ki z = v, so with r1, r2 the roots of r^2 + Kp r + Ki = 0
#     e(t) = v (e^(r1 t) - e^(r2 t)) / (r1 - r2)  ->  0:
# the integral removes the lag v/Kp of proportional control.
title: Joint-space PI control
description: qdot = Kp (q_d - q) + Ki integral (q_d - q) dt

parameters:
  Kp: 4.0
  Ki: 3.0
  v: [0.2, -0.1]
  duration: 20.0
  start: [0.2, 0.8]

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 8.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: line, start: start, goal: start + duration*v, duration: duration}
  error:    {type: Sum, signs: "+-"}
  kp:       {type: Gain, gain: Kp}
  integral: {type: Integrator, x0: [0.0, 0.0]}
  ki:       {type: Gain, gain: Ki}
  command:  {type: Sum, signs: "++"}
  robot:    {type: RobotKinematics, robot: arm, q0: start}
  scope:    {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - robot -> error.in2
  - error -> kp
  - error -> integral
  - integral -> ki
  - kp -> command.in1
  - ki -> command.in2
  - command -> robot
  - planner.pos -> scope.in1
  - robot -> scope.in2
