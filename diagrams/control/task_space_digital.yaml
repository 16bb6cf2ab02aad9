# Task-space kinematic control as a digital controller: the scheme of
# lecture38/task_space_control.yaml computed from the joints and the path sampled at T (zero-
# order holds), its command held between hits t_k = k T:
#     qdot(t) = J^-1(q_k) (mu_d_dot(t_k) + Gamma (mu_d(t_k) - k(q_k)))   on [t_k, t_k + T),
# so the robot at kinematic level moves exactly to q_(k+1) = q_k + T qdot_k. Since
# mu = k(q) is not linear in q, over one sample the task error changes by -Gamma T mu_tilde_k
# plus terms of order T^2 (the arm's curvature, the path's):
#     mu_tilde_(k+1) = (1 - Gamma T) mu_tilde_k + O(T^2),
# the sampled form of the lecture's mu_tilde(t) = mu_tilde(0) e^(-Gamma t): the error decays
# for 0 < Gamma T < 2, to a small lag of order T along the moving path.
title: Task-space kinematic control, digital
description: qdot = J^-1(q_k) (mu_d_dot(t_k) + Gamma (mu_d(t_k) - k(q_k))), held over T

parameters:
  Gamma: 5.0
  T: 0.01
  period: 5

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: period}
  path:    {type: ZeroOrderHold, sample_time: T, label: "$\\mu_d(t_k)$"}
  speed:   {type: ZeroOrderHold, sample_time: T, label: "$\\dot{\\mu}_d(t_k)$"}
  sensor:  {type: ZeroOrderHold, sample_time: T, label: "$q_k$"}
  fk:      {type: ForwardKinematics, robot: arm, label: "$\\mu_k$"}
  error:   {type: Sum, signs: "+-", label: "$\\tilde{\\mu}_k$"}
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}
  jinv:    {type: JacobianInverse, robot: arm}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> path
  - planner.vel -> speed
  - robot -> sensor
  - sensor -> fk
  - path -> error.in1
  - fk -> error.in2
  - error -> gamma
  - speed -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - sensor -> jinv.q
  - jinv -> robot
  - planner.pos -> scope.in1
  - fk -> scope.in2
