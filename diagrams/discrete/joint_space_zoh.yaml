# Joint-space kinematic control with a sampled command (a digital controller): the scheme of
# lecture38/joint_space_control.yaml with a zero-order hold at sample time T on the command,
#     qdot(t) = qdot_d(t_k) + lambda (q_d(t_k) - q(t_k))   on [t_k, t_k + T), t_k = k T.
# On a ramp q_d(t) = q_d(0) + v t the robot at kinematic level integrates the held command
# exactly, and the error at the hits, e_k = q_d(t_k) - q(t_k), obeys
#     e_(k+1) = (1 - lambda T) e_k,   so e_k = (1 - lambda T)^k e_0:
# it decays for lambda T < 1, rings (alternating sign, decaying) for 1 < lambda T < 2, and
# grows for lambda T > 2, where the continuous loop would still converge.
title: Joint-space kinematic control with a zero-order hold
description: qdot = ZOH(qdot_d + lambda (q_d - q)) at sample time T

parameters:
  lambda: 4.0
  T: 0.1

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 2.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: line, start: [0.5, 1.0], goal: [1.5, 0.0], duration: 10.0}
  error:   {type: Sum, signs: "+-"}            # q_tilde = q_d - q
  gain:    {type: Gain, gain: lambda}
  command: {type: Sum, signs: "++"}            # qdot_d + lambda q_tilde
  hold:    {type: ZeroOrderHold, sample_time: T}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.0, 0.0]}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - robot -> error.in2
  - error -> gain
  - planner.vel -> command.in1
  - gain -> command.in2
  - command -> hold
  - hold -> robot
  - planner.pos -> scope.in1
  - robot -> scope.in2
