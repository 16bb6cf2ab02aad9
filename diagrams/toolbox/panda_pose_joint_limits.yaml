# Pose control of the redundant Panda (7 joints, a 6-D pose task), its spare joint kept away
# from the joint limits (Siciliano et al. 3.5.1, eq. 3.57):
#     qdot = J+(q) ([p_d_dot; omega_d] + Gamma [p_d - p; e_O]) + (I - J+ J) k0 grad w(q)
#     w(q) = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2,   qbar the middle of the range
# J J+ = I and J (I - J+ J) = 0, so the pose error obeys the laws of puma560_pose_control.yaml,
#     p_tilde(t) = p_tilde(0) e^(-Gamma t),   theta(t) = theta(0) e^(-Gamma t),
# whatever k0 is. The self-motion (one spare degree of freedom) climbs w as far as it can:
# the joints end nearer the middle of their ranges than with J+ alone (k0 = 0).
title: Panda pose control, null-space joint-limit avoidance
description: qdot = J+ ([p_d_dot; omega_d] + Gamma [p_d - p; e_O]) + (I - J+ J) k0 grad w

parameters:
  Gamma: 5.0
  k0: 50.0

robots:
  arm: {model: panda, task: pose}

simulation: {t_final: 4.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: pose_quintic, duration: 3.0,
            start: [0.45, 0.05, 0.45, 3.0, 0.1, 0.2], goal: [0.35, -0.15, 0.55, 2.8, -0.2, 0.4]}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: PoseError, label: '$[\tilde{p}; e_O]$'}
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}
  limits:  {type: JointLimits, robot: arm, label: {w: '$w$', grad: '$\nabla w$'}}
  k0:      {type: Gain, gain: k0}
  jinv:    {type: JacobianInverse, robot: arm, method: pinv, nullspace: true}
  robot:   {type: RobotKinematics, robot: arm, q0: [0, -0.3, 0, -2.2, 0, 2.0, pi/4]}   # qr
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.desired
  - fk -> error.actual
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - robot -> limits
  - limits.grad -> k0
  - k0 -> jinv.qdot0
  - jinv -> robot
  - robot -> fk
  - planner.pos -> scope.in1
  - fk -> scope.in2
