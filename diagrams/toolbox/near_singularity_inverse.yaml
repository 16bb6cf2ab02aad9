# The run of near_singularity_dls.yaml with J^-1 in place of the damped inverse:
#     qdot = J^-1(q) v,   v = mu_d_dot + Gamma (mu_d - mu)
# As the arm stretches out (q2 -> 0) the path pulls it outwards, along the one direction J
# cannot move it: |qdot| = |J^-1 v| grows like |v| / sigma_min without bound. The block stops
# the run as soon as |qdot| > |v| / singular_tol, which proves sigma_min < singular_tol
# (1e-3 here): exit status 1, "J(q) is singular", the block and the time named, the traces
# up to that instant written. (With singular_tol: 0 it would go on at thousands of rad/s.
# The default 1e-4 is met or not by rounding alone on this path: the arm swings through the
# stretched pose again and again, each time a little differently.)
title: "Near a singularity: J^-1 stops the run"
description: "qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu))"

parameters:
  Gamma: 5.0
  k: 0.05                     # damping (method dls)

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 6.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: via, points: [[1.2, 0.3], [2.0, 0.3], [1.2, 0.3]], times: [0, 2, 4]}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}            # v
  jinv:    {type: JacobianInverse, robot: arm, singular_tol: 1e-3}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.0, 1.2]}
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
