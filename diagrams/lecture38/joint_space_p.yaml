# Joint-space proportional control, no feed-forward:
#     qdot = Kp (q_d - q)
# On a ramp q_d(t) = q_d(0) + v t, starting on it, the error obeys e_dot = v - Kp e:
#     e(t) = v/Kp (1 - e^(-Kp t)),
# a lag of v/Kp that never goes away (the steady-state error of the lecture).
title: Joint-space proportional control
description: qdot = Kp (q_d - q)

parameters:
  Kp: 2.0
  v: [0.2, -0.1]                     # ramp speed of each joint [rad/s]
  duration: 20.0                     # the ramp runs past t_final
  start: [0.2, 0.8]

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 5.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: line, start: start, goal: start + duration*v, duration: duration}
  error:   {type: Sum, signs: "+-"}
  kp:      {type: Gain, gain: Kp}
  robot:   {type: RobotKinematics, robot: arm, q0: start}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - robot -> error.in2
  - error -> kp
  - kp -> robot
  - planner.pos -> scope.in1
  - robot -> scope.in2
