# The lecture's task-space kinematic controller driving a dynamic arm through a joint
# velocity loop (computed torque on the speed):
#     qdot_r = J^-1(q) (mu_d' + Gamma (mu_d - mu))          the lecture's law, a speed command
#     tau = M(q) Kv (qdot_r - qdot) + C(q, qdot) qdot + g(q)   so qddot = Kv (qdot_r - qdot)
# The speed follows its command with the lag 1/Kv, and the task error e = mu_d - mu obeys
#     e' = -Gamma e + J(q) (qdot_r - qdot)
# the lecture's e' = -Gamma e up to the speed error, which decays as e^(-Kv t) plus what the
# command's own rate leaves (|qdot_r'| / Kv): the faster the loop, the closer the kinematic law.
title: Kinematic control of a dynamic arm (joint velocity loop)
description: qdot_r = J^-1 (mu_d' + Gamma (mu_d - mu)), tau = M Kv (qdot_r - qdot) + C qdot + g

parameters:
  Gamma: 5.0
  Kv: 50.0
  period: 5

robots:
  arm: {model: planar, links: [1.0, 0.8], masses: [2.0, 1.2]}

simulation: {t_final: 10.0, dt: 0.001, solver: rk4}

blocks:
  planner:  {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: period}
  fk:       {type: ForwardKinematics, robot: arm}
  error:    {type: Sum, signs: "+-"}            # e = mu_d - mu
  gamma:    {type: Gain, gain: Gamma}
  command:  {type: Sum, signs: "++"}            # mu_d' + Gamma e
  jinv:     {type: JacobianInverse, robot: arm} # qdot_r
  slip:     {type: Sum, signs: "+-"}            # qdot_r - qdot
  kv:       {type: Gain, gain: Kv}              # qddot = Kv (qdot_r - qdot)
  dynamics: {type: InverseDynamics, robot: arm}
  robot:    {type: RobotDynamics, robot: arm, q0: [0.3, 1.2]}
  scope:    {type: Scope, n: 2}

wires:
  - robot.q -> fk
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - robot.q -> jinv.q
  - command -> jinv.v
  - jinv -> slip.in1
  - robot.qdot -> slip.in2
  - slip -> kv
  - robot.q -> dynamics.q
  - robot.qdot -> dynamics.qdot
  - kv -> dynamics.qddot
  - dynamics -> robot
  - planner.pos -> scope.in1
  - fk -> scope.in2
