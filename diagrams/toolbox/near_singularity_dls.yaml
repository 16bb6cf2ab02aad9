# Damped least squares through a singularity: the path leaves the reach of a planar 2R arm
# (|mu_d| up to 2.0 > l1 + l2 = 1.8) and comes back, so the arm must stretch out straight
# (q2 = 0, det J = l1 l2 sin q2 = 0) and fold again:
#     qdot = J^T (J J^T + k^2 I)^-1 v,   v = mu_d_dot + Gamma (mu_d - mu)
# With J = U S V^T each direction gets the gain sigma / (sigma^2 + k^2) <= 1 / (2k), so
#     |qdot| <= |v| / (2k) = 10 |v|   (k = 0.05)
# at every instant, singular or not; the price is a task error while sigma is small, which
# the feedback removes once the path is back inside the workspace. With threshold: eps the
# damping acts only while sigma_min < eps (--set jinv.threshold=0.1). The same run with
# J^-1 is near_singularity_inverse.yaml.
title: "Near a singularity: damped least squares"
description: "qdot = J^T (J J^T + k^2 I)^-1 (mu_d_dot + Gamma (mu_d - mu))"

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
  jinv:    {type: JacobianInverse, robot: arm, method: dls, damping: k}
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
