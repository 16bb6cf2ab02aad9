# The robot at kinematic level with forward kinematics, as one subsystem:
#     qdot -> q = q0 + integral of qdot -> mu = k(q)
# Its inputs are its Inport blocks (qdot), its outputs its Outport blocks (mu, q).
# Included with `{type: Subsystem, file: arm_with_fk.yaml}`; run on its own, qdot is zero.
title: Planar arm with forward kinematics
description: q = q0 + integral of qdot, mu = k(q)

robots:
  arm: {model: planar, links: [1.0, 0.8]}

blocks:
  qdot:  {type: Inport, shape: [2]}
  robot: {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
  fk:    {type: ForwardKinematics, robot: arm}
  mu:    {type: Outport}
  q:     {type: Outport}

wires:
  - qdot -> robot
  - robot -> fk
  - fk -> mu
  - robot -> q
