# A redundant planar 3R arm (3 joints, a 2-D task) that uses its spare joint to stay dexterous:
#     qdot = J+(q) (mu_d_dot + Gamma (mu_d - mu)) + (I - J+ J) k0 grad w(q),   w = sqrt(det J J^T)
# J (I - J+ J) = 0, so the null-space term moves the joints without moving the end effector:
# the task error still obeys mu_tilde(t) = mu_tilde(0) e^(-Gamma t), exactly as with J+ alone
# (diagrams/lecture38/task_space_redundant_3r.yaml, the same arm and path; k0 = 0 is that run),
# while the self-motion climbs the manipulability w (Siciliano et al. 3.5.1, eq. 3.54).
title: Redundant 3R arm, null-space manipulability gain
description: qdot = J+ (mu_d_dot + Gamma (mu_d - mu)) + (I - J+ J) k0 grad w

parameters:
  Gamma: 3.0
  k0: 2.0                      # gain of the secondary objective

robots:
  arm: {model: planar, links: [0.8, 0.6, 0.4]}

simulation: {t_final: 8.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [0.9, 0.6], radius: 0.25, period: 4}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}
  manip:   {type: Manipulability, robot: arm, label: {w: '$w$', grad: '$\nabla w$'}}
  k0:      {type: Gain, gain: k0}                       # qdot0 = k0 grad w
  jinv:    {type: JacobianInverse, robot: arm, method: pinv, nullspace: true}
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
  - robot -> manip
  - manip.grad -> k0
  - k0 -> jinv.qdot0
  - jinv -> robot
  - robot -> fk
  - planner.pos -> scope.in1
  - fk -> scope.in2
