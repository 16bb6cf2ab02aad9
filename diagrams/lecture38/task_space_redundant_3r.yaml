# Task-space kinematic control of a redundant planar 3R arm (3 joints, a 2-D task), with the
# pseudo-inverse J+ = J^T (J J^T)^-1 in place of J^-1:
#     qdot = J+(q) (mu_d_dot + Gamma (mu_d - mu))
# J J+ = I, so the task error still obeys mu_tilde(t) = mu_tilde(0) e^(-Gamma t).
title: Task-space control of a redundant 3R arm (pseudo-inverse)
description: qdot = J+(q) (mu_d_dot + Gamma (mu_d - mu))

parameters:
  Gamma: 3.0

robots:
  arm: {model: planar, links: [0.8, 0.6, 0.4]}

simulation: {t_final: 8.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [0.9, 0.6], radius: 0.25, period: 4}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}
  jinv:    {type: JacobianInverse, robot: arm, method: pinv}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.2, 0.9, 0.6]}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
  - planner.pos -> scope.in1
  - fk -> scope.in2
