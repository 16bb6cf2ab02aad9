# The lecture's task-space scheme, stopped once it has converged: a Stop ends the run where
# the task error's norm falls through tol. The error obeys mu_tilde(t) = mu_tilde(0) e^(-Gamma t),
# so the run ends at
#     t* = ln(|mu_tilde(0)| / tol) / Gamma.
title: Task-space control, stopped on convergence
description: qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu)); stop at |mu_d - mu| = tol

parameters:
  Gamma: 5.0
  period: 5
  tol: 1.0e-4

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
  norm:    {type: Function, inputs: [e], expr: "sqrt(e @ e)"}
  stop:    {type: Stop, level: tol, direction: falling}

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
  - error -> norm.e
  - norm -> stop
