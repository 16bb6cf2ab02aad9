# Joint-space computed torque of a two-link arm sent to a set point past the stop of its
# first joint (qlim 0.8 rad), the stop an impact with restitution e:
#     tau = M(q) (Kp (q_d - q) - Kd qdot) + C(q, qdot) qdot + g(q)
# Away from the stop the model cancels the arm's dynamics: e'' + Kd e' + Kp e = 0 joint by
# joint, critically damped (Kd = 2 sqrt(Kp) = 2 w), so from (e0, e0') at an instant,
#     e(s) = (e0 + (e0' + w e0) s) e^(-w s)   s after it.
# Joint 1 reaches the stop where e1 = q_d1 - 0.8, rebounds at e times its speed, and is
# pulled back by the same law: a series of impacts, then it rests on the stop (the command
# presses it there for good). While it rests, the stop's reaction couples into joint 2:
#     q2'' = a2 + (M21 / M22) a1,   a = Kp (q_d - q) - Kd qdot   (no longer e2'' = -...).
title: Computed torque against a joint stop
description: tau = M(q) (Kp (q_d - q) - Kd qdot) + C qdot + g; joint 1 bounces on its stop, then rests

parameters:
  Kp: 25.0
  Kd: 2*sqrt(Kp)
  e: 0.5

robots:
  arm: {model: planar, links: [1.0, 0.8], masses: [2.0, 1.2], qlim: [[-1.0, 0.8], [-2.5, 2.5]]}

simulation: {t_final: 1.0, dt: 0.001, solver: rk4}

blocks:
  setpoint: {type: Constant, value: [1.2, 0.2]}    # q_d: joint 1 past its stop at 0.8
  error:    {type: Sum, signs: "+-"}               # q_d - q
  kp:       {type: Gain, gain: Kp}
  kd:       {type: Gain, gain: -Kd}
  command:  {type: Sum, signs: "++"}               # a = Kp (q_d - q) - Kd qdot
  dynamics: {type: InverseDynamics, robot: arm}
  robot:    {type: RobotDynamics, robot: arm, q0: [0.0, 0.8], limits: true, restitution: e}
  scope:    {type: Scope, n: 2}

wires:
  - setpoint -> error.in1
  - robot.q -> error.in2
  - error -> kp
  - robot.qdot -> kd
  - kp -> command.in1
  - kd -> command.in2
  - robot.q -> dynamics.q
  - robot.qdot -> dynamics.qdot
  - command -> dynamics.qddot
  - dynamics -> robot
  - setpoint -> scope.in1
  - robot.q -> scope.in2
