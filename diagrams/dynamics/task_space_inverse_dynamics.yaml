# Task-space inverse dynamics control of a two-link arm along a circle:
#     qddot = J^-1(q) (mu_d'' + Kd (mu_d' - mu') + Kp (mu_d - mu) - J'(q, qdot) qdot)
#     tau = M(q) qddot + C(q, qdot) qdot + g(q)
# The arm then moves with qddot, so mu'' = J qddot + J' qdot, and the task error
# e = mu_d - mu obeys e'' + Kd e' + Kp e = 0 (critically damped at Kd = 2 sqrt(Kp)).
title: Task-space inverse dynamics control
description: qddot = J^-1 (mu_d'' + Kd e' + Kp e - J' qdot), tau = M qddot + C qdot + g

parameters:
  Kp: 36.0
  Kd: 2*sqrt(Kp)
  period: 5

robots:
  arm: {model: planar, links: [1.0, 0.8], masses: [2.0, 1.2]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: period}
  fk:       {type: ForwardKinematics, robot: arm}           # mu = k(q)
  jacobian: {type: Jacobian, robot: arm}
  velocity: {type: Product, matrix: true}                   # mu' = J qdot
  bias:     {type: JacobianDot, robot: arm}                 # J' qdot
  error:    {type: Sum, signs: "+-"}                        # e = mu_d - mu
  rate:     {type: Sum, signs: "+-"}                        # e' = mu_d' - mu'
  kp:       {type: Gain, gain: Kp}
  kd:       {type: Gain, gain: Kd}
  command:  {type: Sum, signs: "+++-"}                      # mu_d'' + Kd e' + Kp e - J' qdot
  jinv:     {type: JacobianInverse, robot: arm}             # qddot = J^-1 (...)
  dynamics: {type: InverseDynamics, robot: arm}
  robot:    {type: RobotDynamics, robot: arm, q0: [0.3, 1.2]}
  scope:    {type: Scope, n: 2}

wires:
  - robot.q -> fk
  - robot.q -> jacobian
  - jacobian -> velocity.in1
  - robot.qdot -> velocity.in2
  - robot.q -> bias.q
  - robot.qdot -> bias.qdot
  - planner.pos -> error.in1
  - fk -> error.in2
  - planner.vel -> rate.in1
  - velocity -> rate.in2
  - error -> kp
  - rate -> kd
  - planner.acc -> command.in1
  - kd -> command.in2
  - kp -> command.in3
  - bias -> command.in4
  - robot.q -> jinv.q
  - command -> jinv.v
  - robot.q -> dynamics.q
  - robot.qdot -> dynamics.qdot
  - jinv -> dynamics.qddot
  - dynamics -> robot
  - planner.pos -> scope.in1
  - fk -> scope.in2
