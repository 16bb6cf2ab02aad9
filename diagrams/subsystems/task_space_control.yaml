# Task-space kinematic control, the robot and its forward kinematics one subsystem (plant):
#     qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu))
# Since mu_dot = J qdot, the task error mu_tilde = mu_d - mu obeys mu_tilde_dot = -Gamma mu_tilde:
#     mu_tilde(t) = mu_tilde(0) e^(-Gamma t)
# The same scheme as diagrams/lecture38/task_space_control.yaml: its traces are that file's,
# with robot.q named plant.robot.q and fk.mu plant.fk.mu.
title: Task-space kinematic control (the arm as a subsystem)
description: qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu))

parameters:
  Gamma: 5.0
  period: 5

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: period}
  error:   {type: Sum, signs: "+-"}            # mu_tilde = mu_d - mu
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}            # mu_d_dot + Gamma mu_tilde
  jinv:    {type: JacobianInverse, robot: arm}
  plant:   {type: Subsystem, file: arm_with_fk.yaml, set: {arm.links: [1.0, 0.8]}}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - plant.mu -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - plant.q -> jinv.q
  - jinv -> plant.qdot
  - planner.pos -> scope.in1
  - plant.mu -> scope.in2
