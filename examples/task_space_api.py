"""The lecture's task-space scheme built with the Python API instead of a YAML file.

    qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - mu))

Run: .venv/bin/python examples/task_space_api.py
"""

import numpy as np

import blocksim

GAMMA = 5.0

diagram = blocksim.load({
    "title": "Task-space kinematic control (Python API)",
    "parameters": {"Gamma": GAMMA},
    "robots": {"arm": {"model": "planar", "links": [1.0, 0.8]}},
    "simulation": {"t_final": 5.0, "dt": 1e-3, "solver": "rk4"},
    "blocks": {
        "planner": {"type": "TrajectoryPlanner", "profile": "circle", "center": [1.0, 0.5],
                    "radius": 0.3, "period": 5.0},
        "fk": {"type": "ForwardKinematics", "robot": "arm"},
        "error": {"type": "Sum", "signs": "+-"},
        "gamma": {"type": "Gain", "gain": "Gamma"},
        "command": {"type": "Sum", "signs": "++"},
        "jinv": {"type": "JacobianInverse", "robot": "arm"},
        "robot": {"type": "RobotKinematics", "robot": "arm", "q0": [0.3, 1.2]},
    },
    "wires": ["planner.pos -> error.in1", "fk -> error.in2", "error -> gamma",
              "planner.vel -> command.in1", "gamma -> command.in2", "command -> jinv.v",
              "robot -> jinv.q", "jinv -> robot", "robot -> fk"],
})

result = diagram.run()
error = result["error.out"]
law = error[0] * np.exp(-GAMMA * result.t)[:, None]
print(f"{len(result.t)} samples in {result.wall_time:.3f} s")
print(f"|mu_tilde(0)| = {np.linalg.norm(error[0]):.4f}, |mu_tilde(5 s)| = {np.linalg.norm(error[-1]):.3e}")
print(f"largest deviation from mu_tilde(0) e^(-Gamma t): {np.abs(error - law).max():.2e}")
