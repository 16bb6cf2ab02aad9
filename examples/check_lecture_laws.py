"""Run every lecture diagram and check its error against the closed-form law it should obey.

Run: .venv/bin/python examples/check_lecture_laws.py [--solver rk45]
"""

import argparse
from pathlib import Path

import numpy as np

import blocksim

LECTURE = Path(__file__).resolve().parent.parent / "diagrams" / "lecture38"


def exponential(rate_parameter):
    """error(t) = error(0) e^(-rate t)."""
    def law(result, parameters):
        rate = parameters[rate_parameter]
        return result["error.out"][0] * np.exp(-rate * result.t)[:, None]
    return law


def p_ramp(result, parameters):
    """e(t) = v/Kp (1 - e^(-Kp t))."""
    kp, v = parameters["Kp"], parameters["v"]
    return v / kp * (1 - np.exp(-kp * result.t))[:, None]


def pi_ramp(result, parameters):
    """e(t) = v (e^(r1 t) - e^(r2 t)) / (r1 - r2), r1,2 the roots of r^2 + Kp r + Ki."""
    r1, r2 = np.roots([1.0, parameters["Kp"], parameters["Ki"]]).astype(complex)
    t = result.t
    shape = t * np.exp(r1.real * t) if abs(r1 - r2) < 1e-12 else \
        ((np.exp(r1 * t) - np.exp(r2 * t)) / (r1 - r2)).real
    return parameters["v"] * shape[:, None]


def constant_error(result, parameters):
    """Open loop: mu_d - mu keeps its initial value (zero when the robot starts on the path)."""
    return np.broadcast_to(result["error.out"][0], result["error.out"].shape)


LAWS = {
    "inverse_differential_kinematics.yaml": ("mu_d - mu = mu_d(0) - mu(0)", constant_error),
    "joint_space_control.yaml": ("q_tilde(0) e^(-lambda t)", exponential("lambda")),
    "joint_space_p.yaml": ("v/Kp (1 - e^(-Kp t))", p_ramp),
    "joint_space_pi.yaml": ("v (e^(r1 t) - e^(r2 t))/(r1 - r2)", pi_ramp),
    "task_space_control.yaml": ("mu_tilde(0) e^(-Gamma t)", exponential("Gamma")),
    "task_space_redundant_3r.yaml": ("mu_tilde(0) e^(-Gamma t)", exponential("Gamma")),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="rk4")
    solver = parser.parse_args().solver
    print(f"{'diagram':<38} {'law':<36} {'max |error - law|':>18}")
    for name, (text, law) in LAWS.items():
        diagram = blocksim.load(LECTURE / name)
        result = diagram.run(solver=solver)
        deviation = np.abs(result["error.out"] - law(result, diagram.parameters)).max()
        print(f"{name:<38} {text:<36} {deviation:>18.2e}")


if __name__ == "__main__":
    main()
