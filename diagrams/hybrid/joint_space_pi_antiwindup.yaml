# joint_space_pi_limits.yaml with anti-windup: the integral z = integral (q_d - q) dt is a
# limited integrator within [-zmax, zmax], so while the joint rests on its stop z cannot wind
# up past zmax, and the joint leaves the stop where Kp e + Ki z turns negative, at the latest
# where q_d1 has come back by Ki zmax / Kp below it:
#     pi - asin((0.6 - 0.3) / 0.5) <= t_leave <= pi - asin((0.6 - Ki zmax / Kp - 0.3) / 0.5)
title: Joint-space PI control against a joint limit, with anti-windup
description: qdot = Kp e + Ki z, z = integral e dt kept within [-zmax, zmax]

parameters:
  Kp: 4.0
  Ki: 3.0
  zmax: 0.02

robots:
  arm: {model: planar, links: [1.0, 0.8], qlim: [[-1.0, 0.6], [-2.5, 2.5]]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: sine, offset: [0.3, 0.8], amplitude: [0.5, 0.0], omega: 1.0}
  error:    {type: Sum, signs: "+-"}
  kp:       {type: Gain, gain: Kp}
  integral: {type: Integrator, x0: [0.0, 0.0], lower: -zmax, upper: zmax}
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
