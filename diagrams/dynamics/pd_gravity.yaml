# PD control with gravity compensation of a two-link arm in a vertical plane:
#     tau = Kp (q_d - q) - Kd qdot + g(q)
# For Kp, Kd > 0 the setpoint q_d is globally asymptotically stable (Takegaki and Arimoto,
# 1981): V = 1/2 qdot' M(q) qdot + 1/2 e' Kp e, e = q_d - q, has V' = -qdot' Kd qdot <= 0.
# The approach is not a closed form (M(q) couples the joints), but the arm settles at q_d.
title: PD control with gravity compensation
description: tau = Kp (q_d - q) - Kd qdot + g(q)

parameters:
  Kp: 60.0
  Kd: 15.0

robots:
  arm: {model: planar, links: [1.0, 0.8], masses: [2.0, 1.2]}   # rods; gravity [0, -9.81]

simulation: {t_final: 6.0, dt: 0.001, solver: rk4}

blocks:
  target:  {type: TrajectoryPlanner, profile: setpoint, value: [0.8, 0.6]}   # q_d
  error:   {type: Sum, signs: "+-"}              # e = q_d - q
  kp:      {type: Gain, gain: Kp}
  kd:      {type: Gain, gain: Kd}
  gravity: {type: Gravity, robot: arm}           # g(q)
  torque:  {type: Sum, signs: "+-+"}             # Kp e - Kd qdot + g(q)
  robot:   {type: RobotDynamics, robot: arm, q0: [-1.2, 0.3]}
  fk:      {type: ForwardKinematics, robot: arm}
  scope:   {type: Scope, n: 2}

wires:
  - target.pos -> error.in1
  - robot.q -> error.in2
  - error -> kp
  - robot.qdot -> kd
  - kp -> torque.in1
  - kd -> torque.in2
  - robot.q -> gravity
  - gravity -> torque.in3
  - torque -> robot
  - robot.q -> fk
  - target.pos -> scope.in1
  - robot.q -> scope.in2
