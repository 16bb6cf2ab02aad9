# Task-space kinematic control, forward kinematics in the feedback path:
#     qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu))
# Since mu_dot = J qdot, the task error mu_tilde = mu_d - mu obeys mu_tilde_dot = -Gamma mu_tilde:
#     mu_tilde(t) = mu_tilde(0) e^(-Gamma t)
title: Task-space kinematic control
description: qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu))

parameters:
  Gamma: 5.0
  period: 5

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: period}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}            # mu_tilde = mu_d - mu
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}            # mu_d_dot + Gamma mu_tilde
  jinv:    {type: JacobianInverse, robot: arm}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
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
