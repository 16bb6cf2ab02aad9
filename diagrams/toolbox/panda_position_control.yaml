# Task-space position control of the Franka Emika Panda (7 joints, a 3-D position task):
#     qdot = J+(q) (p_d_dot + Gamma (p_d - p)),   J+ = J^T (J J^T)^-1
# J is the 3 x 7 position rows of the geometric Jacobian; J J+ = I, so p_dot = J qdot =
# p_d_dot + Gamma p_tilde and the position error obeys p_tilde(t) = p_tilde(0) e^(-Gamma t).
# The orientation of the hand is left free (the extra joints move it as J+ sees fit).
title: Task-space position control, Franka Emika Panda
description: qdot = J+(q) (p_d_dot + Gamma (p_d - p))

parameters:
  Gamma: 5.0

robots:
  arm: {model: panda}

simulation: {t_final: 6.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [0.45, 0.0, 0.45], radius: 0.1, period: 4}
  fk:      {type: ForwardKinematics, robot: arm}      # p = [x, y, z]
  error:   {type: Sum, signs: "+-"}
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}
  jinv:    {type: JacobianInverse, robot: arm, method: pinv}
  robot:   {type: RobotKinematics, robot: arm, q0: [0, -0.3, 0, -2.2, 0, 2.0, pi/4]}   # the Panda's ready pose qr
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
