# Joint-space PI control as a digital controller: the scheme of lecture38/joint_space_pi.yaml
# computed from the joint positions and the path sampled at T (zero-order holds), the
# integral a DiscreteIntegrator, the command held between hits t_k = k T:
#     e_k = q_d(t_k) - q(t_k),   I_(k+1) = I_k + T e_k,   I_0 = 0,
#     qdot(t) = Kp e_k + Ki I_k   on [t_k, t_k + T).
# The robot at kinematic level integrates the held command exactly, so on a ramp
# q_d(t) = q_d(0) + v t, starting on it (e_0 = 0), the error at the hits obeys
#     e_(k+1) = (1 - Kp T) e_k - Ki T I_k + v T,   I_(k+1) = I_k + T e_k:
# a linear recurrence whose matrix [[1 - Kp T, -Ki T], [T, 1]] has eigenvalues 0.95 and 0.85
# (Kp = 4, Ki = 3, T = 0.05), so e_k -> 0: the integral removes the lag v/Kp of P control,
# as in the continuous loop.
title: Joint-space PI control, digital
description: qdot = Kp e_k + Ki I_k, I_(k+1) = I_k + T e_k, held over each sample time T

parameters:
  Kp: 4.0
  Ki: 3.0
  T: 0.05
  v: [0.2, -0.1]
  duration: 20.0
  start: [0.2, 0.8]

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 8.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: line, start: start, goal: start + duration*v, duration: duration}
  path:     {type: ZeroOrderHold, sample_time: T, label: "$q_d(t_k)$"}
  sensor:   {type: ZeroOrderHold, sample_time: T, label: "$q_k$"}
  error:    {type: Sum, signs: "+-", label: "$e_k$"}
  kp:       {type: Gain, gain: Kp}
  integral: {type: DiscreteIntegrator, sample_time: T, x0: [0.0, 0.0], label: "$I_k$"}
  ki:       {type: Gain, gain: Ki}
  command:  {type: Sum, signs: "++"}
  robot:    {type: RobotKinematics, robot: arm, q0: start}
  scope:    {type: Scope, n: 2}

wires:
  - planner.pos -> path
  - robot -> sensor
  - path -> error.in1
  - sensor -> error.in2
  - error -> kp
  - error -> integral
  - integral -> ki
  - kp -> command.in1
  - ki -> command.in2
  - command -> robot
  - planner.pos -> scope.in1
  - robot -> scope.in2
