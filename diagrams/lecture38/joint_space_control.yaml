# Joint-space kinematic control, feed-forward plus feedback:
#     qdot = qdot_d + lambda (q_d - q)
# so the error q_tilde = q_d - q obeys q_tilde_dot + lambda q_tilde = 0:
#     q_tilde(t) = q_tilde(0) e^(-lambda t)
title: Joint-space kinematic control (feed-forward + feedback)
description: qdot = qdot_d + lambda (q_d - q)

parameters:
  lambda: 4.0
  omega: 2*pi/5

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 5.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: sine, offset: [0.5, 1.0], amplitude: [0.4, 0.3], omega: omega}
  error:   {type: Sum, signs: "+-"}            # q_tilde = q_d - q
  gain:    {type: Gain, gain: lambda}
  command: {type: Sum, signs: "++"}            # qdot = qdot_d + lambda q_tilde
  robot:   {type: RobotKinematics, robot: arm, q0: [0.0, 0.0]}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - robot -> error.in2
  - error -> gain
  - planner.vel -> command.in1
  - gain -> command.in2
  - command -> robot
  - planner.pos -> scope.in1
  - robot -> scope.in2
