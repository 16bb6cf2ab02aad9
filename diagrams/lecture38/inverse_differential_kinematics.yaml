# Inverse differential kinematics (open loop, feed-forward), task space:
#     qdot = J^-1(q) mu_d_dot
# It tracks mu_d only when the robot starts on the path, mu(0) = mu_d(0); the start pose q0
# below is the inverse kinematics of mu_d(0), computed from the parameters. Start it anywhere
# else (blocksim run ... --set robot.q0=[0.3,1.2]) and the initial error stays for ever:
# mu_d - mu = mu_d(0) - mu(0), since mu_dot = J qdot = mu_d_dot.
title: Inverse differential kinematics (open loop)
description: qdot = J^-1(q) mu_d_dot

parameters:
  l1: 1.0
  l2: 0.8
  cx: 1.0               # circle centre and radius of the desired path
  cy: 0.5
  radius: 0.3
  period: 5.0
  x0: cx + radius       # mu_d(0): the circle starts at phase 0
  y0: cy
  q2_0: acos((x0**2 + y0**2 - l1**2 - l2**2) / (2*l1*l2))
  q1_0: atan2(y0, x0) - atan2(l2*sin(q2_0), l1 + l2*cos(q2_0))

robots:
  arm: {model: planar, links: [l1, l2]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [cx, cy], radius: radius, period: period}
  jinv:    {type: JacobianInverse, robot: arm}
  robot:   {type: RobotKinematics, robot: arm, q0: [q1_0, q2_0]}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}            # mu_tilde = mu_d - mu, watched, not fed back
  scope:   {type: Scope, n: 2}

wires:
  - planner.vel -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
  - planner.pos -> error.in1
  - fk -> error.in2
  - planner.pos -> scope.in1
  - fk -> scope.in2
