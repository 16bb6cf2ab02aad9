# Jacobian-transpose scheme (Siciliano et al. 3.7.2), to a fixed target mu_d:
#     qdot = J^T(q) K (mu_d - mu)
# No inverse of J is computed. With V = 1/2 e^T K e, e = mu_d - mu, and e_dot = -J qdot:
#     V_dot = -e^T K J J^T K e = -|qdot|^2 <= 0
# so |e| never grows (K = k I) and 1/2 k |e(t)|^2 = 1/2 k |e(0)|^2 - integral_0^t |qdot|^2 dt;
# e tends to 0 unless K e falls into the null space of J^T (a singular configuration).
# A moving target would leave a tracking error: there is no feed-forward term.
title: Jacobian-transpose scheme, planar 2R
description: qdot = J^T(q) K (mu_d - mu)

parameters:
  k: 8.0
  target: [0.6, 1.2]

robots:
  arm: {model: planar, links: [1.0, 0.8]}

simulation: {t_final: 5.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: setpoint, value: target}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}                  # e = mu_d - mu
  gain:    {type: Gain, gain: k}
  jt:      {type: JacobianInverse, robot: arm, method: transpose}
  robot:   {type: RobotKinematics, robot: arm, q0: [-0.4, 1.5]}
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gain
  - gain -> jt.v
  - robot -> jt.q
  - jt -> robot
  - robot -> fk
  - planner.pos -> scope.in1
  - fk -> scope.in2
