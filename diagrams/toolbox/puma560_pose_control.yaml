# Pose control of a 6-joint arm, position and orientation (Siciliano et al. 3.7.3, angle-axis):
#     qdot = J^-1(q) ([p_d_dot; omega_d] + Gamma [p_d - p; e_O]),   e_O = theta r of R_d R^T
# J is the geometric Jacobian, rows [v; omega]; the planner moves the pose on a straight line
# and turns it by slerp, vel = [p_d_dot, omega_d]. Since J qdot = [p_dot; omega]:
#     p_tilde(t) = p_tilde(0) e^(-Gamma t)
# and the angle theta of R_d R^T obeys theta_dot = r^T (omega_d - R_e omega) = -Gamma theta
# (r^T (I - R_e) omega_d = 0 because R_e^T r = r), so |e_O(t)| = theta(0) e^(-Gamma t) too.
# A difference of rotation vectors in place of e_O would not be an error on SO(3).
title: Pose control of the Puma 560 (angle-axis orientation error)
description: qdot = J^-1(q) ([p_d_dot; omega_d] + Gamma [p_d - p; e_O])

parameters:
  Gamma: 5.0
  qn: [0, pi/4, -pi, 0, pi/4, 0]               # the Puma's nominal pose, away from singularities

robots:
  arm: {model: puma560, task: pose}

simulation: {t_final: 5.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: pose_quintic, duration: 3.0,
            start: [0.55, -0.10, 0.60, 0.2, 1.4, -0.1], goal: [0.45, 0.20, 0.50, 0.0, 1.9, 0.3]}
  fk:      {type: ForwardKinematics, robot: arm}          # mu = [p, theta r]
  error:   {type: PoseError, label: '$[\tilde{p}; e_O]$'}     # [p_d - p; e_O(R_d, R)]
  gamma:   {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}                      # [p_d_dot; omega_d] + Gamma error
  jinv:    {type: JacobianInverse, robot: arm}
  robot:   {type: RobotKinematics, robot: arm, q0: qn}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.desired
  - fk -> error.actual
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
  - planner.pos -> scope.in1
  - fk -> scope.in2
