# The lecture's joint-space PI scheme on an arm whose first joint stops at 0.6 rad:
#     qdot = Kp (q_d - q) + Ki integral (q_d - q) dt,  q within qlim (limits: true)
# The reference q_d1 = 0.3 + 0.5 sin t goes past the stop. While the joint rests on it the
# integral winds up: the joint leaves the stop only where Kp e + Ki z turns negative, well
# after q_d1 has come back. With Ki = 0 (proportional control) the command Kp (q_d1 - 0.6)
# turns negative exactly where q_d1 falls through the stop:
#     t_leave = pi - asin((0.6 - 0.3) / 0.5)   (Ki = 0)
# joint_space_pi_antiwindup.yaml bounds the integral (a limited integrator) instead.
title: Joint-space PI control against a joint limit
description: qdot = Kp e + Ki integral e dt, the joint held at its limit

parameters:
  Kp: 4.0
  Ki: 3.0

robots:
  arm: {model: planar, links: [1.0, 0.8], qlim: [[-1.0, 0.6], [-2.5, 2.5]]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: sine, offset: [0.3, 0.8], amplitude: [0.5, 0.0], omega: 1.0}
  error:    {type: Sum, signs: "+-"}
  kp:       {type: Gain, gain: Kp}
  integral: {type: Integrator, x0: [0.0, 0.0]}
  ki:       {type: Gain, gain: Ki}
  command:  {type: Sum, signs: "++"}
  robot:    {type: RobotKinematics, robot: arm, q0: [0.3, 0.8], limits: true}
  scope:    {type: Scope, n: 2}

wires:
  - planner.pos -> error.in1
  - robot -> error.in2
  - error -> kp
  - error -> integral
  - integral -> ki
  - kp -> command.in1
  - ki -> command.in2
  - command -> robot
  - planner.pos -> scope.in1
  - robot -> scope.in2
