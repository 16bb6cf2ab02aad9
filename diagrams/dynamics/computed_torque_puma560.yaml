# Joint-space computed torque (inverse dynamics control) of the Puma 560 (its published dynamics, motors and friction too):
#     tau = M(q) (qdd_d + Kd (qd_d - qdot) + Kp (q_d - q)) + C(q, qdot) qdot + g(q)
# The model cancels the arm's own dynamics (its friction too: InverseDynamics includes it), so the error e = q_d - q obeys, joint by joint,
#     e'' + Kd e' + Kp e = 0
# critically damped at Kd = 2 sqrt(Kp) (e = (e0 + (e0' + w e0) t) e^(-w t), w = sqrt(Kp)),
# underdamped below it (blocksim run ... --set Kd=3).
title: Joint-space computed torque of the Puma 560
description: tau = M(q) (qdd_d + Kd (qd_d - qdot) + Kp (q_d - q)) + C(q, qdot) qdot + g(q)

parameters:
  Kp: 25.0
  Kd: 2*sqrt(Kp)
  omega: 2*pi/4

robots:
  arm: {model: puma560}

simulation: {t_final: 6.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: sine, offset: [0, 0.8, -2.4, 0, 0.8, 0], amplitude: [0.8, 0.3, 0.4, 0.6, 0.4, 0.9], omega: omega}
  error:    {type: Sum, signs: "+-"}           # e = q_d - q
  rate:     {type: Sum, signs: "+-"}           # e' = qd_d - qdot
  kp:       {type: Gain, gain: Kp}
  kd:       {type: Gain, gain: Kd}
  command:  {type: Sum, signs: "+++"}          # qdd_d + Kd e' + Kp e
  dynamics: {type: InverseDynamics, robot: arm}
  robot:    {type: RobotDynamics, robot: arm, q0: [0.3, 0.6, -2.2, 0.2, 0.6, 0.3]}
  fk:       {type: ForwardKinematics, robot: arm}
  scope:    {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - robot.q -> error.in2
  - planner.vel -> rate.in1
  - robot.qdot -> rate.in2
  - error -> kp
  - rate -> kd
  - planner.acc -> command.in1
  - kd -> command.in2
  - kp -> command.in3
  - robot.q -> dynamics.q
  - robot.qdot -> dynamics.qdot
  - command -> dynamics.qddot
  - dynamics -> robot
  - robot.q -> fk
  - planner.pos -> scope.in1
  - robot.q -> scope.in2
