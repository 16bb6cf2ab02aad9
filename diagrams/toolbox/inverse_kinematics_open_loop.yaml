# The lecture's open loop in its strict form: the Jacobian is taken at the desired joint
# positions q_d = k^-1(mu_d), from inverse kinematics, not at the measured ones:
#     qdot = J^-1(q_d) mu_d_dot,   q_d = k^-1(mu_d)   (closed form, elbow down: q2 >= 0)
# Since d q_d/dt = J^-1(q_d) mu_d_dot, q(t) - q_d(t) = q0 - q_d(0) for ever: started on the
# path (q0 = q_d(0), below) the robot follows it exactly; started elsewhere
# (blocksim run ... --set robot.q0=[0.3,1.2]) it keeps its initial joint error, and nothing
# in the loop can see it. Compare diagrams/lecture38/inverse_differential_kinematics.yaml,
# which takes J at the measured q.
title: Open loop with inverse kinematics (strict form)
description: qdot = J^-1(q_d) mu_d_dot, q_d = k^-1(mu_d)

parameters:
  l1: 1.0
  l2: 0.8
  cx: 1.0
  cy: 0.5
  radius: 0.3
  period: 5.0
  x0: cx + radius       # mu_d(0)
  y0: cy
  q2_0: acos((x0**2 + y0**2 - l1**2 - l2**2) / (2*l1*l2))
  q1_0: atan2(y0, x0) - atan2(l2*sin(q2_0), l1 + l2*cos(q2_0))

robots:
  arm: {model: planar, links: [l1, l2]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [cx, cy], radius: radius, period: period}
  ik:      {type: InverseKinematics, robot: arm, branch: down}     # q_d = k^-1(mu_d)
  jinv:    {type: JacobianInverse, robot: arm}                     # J^-1(q_d) mu_d_dot
  robot:   {type: RobotKinematics, robot: arm, q0: [q1_0, q2_0]}
  fk:      {type: ForwardKinematics, robot: arm}
  qerror:  {type: Sum, signs: "+-"}            # q_d - q: constant
  error:   {type: Sum, signs: "+-"}            # mu_d - mu, watched, not fed back
  scope:   {type: Scope, n: 2}

wires:
  - planner.pos -> ik
  - ik -> jinv.q
  - planner.vel -> jinv.v
  - jinv -> robot
  - robot -> fk
  - ik -> qerror.in1
  - robot -> qerror.in2
  - planner.pos -> error.in1
  - fk -> error.in2
  - planner.pos -> scope.in1
  - fk -> scope.in2
