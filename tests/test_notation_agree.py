"""The drawing and the plots infer the notation the same way, through Functions and
subsystems alike: a planner in task space gives mu_d and mu_d dot in both."""

import pytest

import blocksim
from blocksim.present.draw import Picture
from blocksim.present.notation import Notation
from conftest import ROOT

ARM = (ROOT / "diagrams" / "subsystems" / "arm_with_fk.yaml").read_text()
LAW = """title: Task space, the law a Function
parameters: {Gamma: 5.0}
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 0.1, dt: 0.001}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 5}
  law:     {type: Function, inputs: [mu_d, mu_d_dot, mu], expr: "mu_d_dot + Gamma * (mu_d - mu)"}
  jinv:    {type: JacobianInverse, robot: arm}
PLANT
wires:
  - planner.pos -> law.mu_d
  - planner.vel -> law.mu_d_dot
  - MU -> law.mu
  - law -> jinv.v
  - Q -> jinv.q
  - jinv -> QDOT
FK_WIRE"""
INLINE = ("  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}\n"
          "  fk:      {type: ForwardKinematics, robot: arm}", "fk.mu", "robot", "robot",
          "  - robot -> fk\n")
BOXED = ("  plant:   {type: Subsystem, file: arm_with_fk.yaml}", "plant.mu", "plant.q",
         "plant.qdot", "")


@pytest.mark.parametrize("parts", [INLINE, BOXED], ids=["inline", "subsystem"])
@pytest.mark.parametrize("expand", [False, True])
def test_the_planner_of_a_task_space_function_law_is_mu_d_in_the_drawing_and_the_plots(
        write_diagram, parts, expand):
    write_diagram(ARM, "arm_with_fk.yaml")
    plant, mu, q, qdot, fk = parts
    text = (LAW.replace("PLANT", plant).replace("MU", mu).replace("QDOT", qdot)
            .replace("Q ->", f"{q} ->").replace("FK_WIRE", fk))
    diagram = blocksim.load(write_diagram(text))
    drawn = dict(zip((str(w) for w in Picture(diagram, expand).diagram.wires),
                     Picture(diagram, expand).labels))
    assert drawn["planner.pos -> law.mu_d"] == "$\\mu_d$"
    assert drawn["planner.vel -> law.mu_d_dot"] == "$\\dot{\\mu}_d$"
    plots = Notation(diagram)  # what the plots' titles and legends use
    assert plots.signal("planner", "pos") == "\\mu_d"
    assert plots.signal("planner", "vel") == "\\dot{\\mu}_d"


def test_a_joint_space_law_as_a_function_stays_q_d(write_diagram):
    text = (LAW.replace("PLANT", "  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}")
            .replace("  jinv:    {type: JacobianInverse, robot: arm}\n", "")
            .replace("MU -> law.mu", "robot -> law.mu").replace("  - law -> jinv.v\n", "")
            .replace("  - Q -> jinv.q\n", "").replace("jinv -> QDOT", "law -> robot")
            .replace("FK_WIRE", ""))
    diagram = blocksim.load(write_diagram(text))
    assert dict(zip(map(str, Picture(diagram).diagram.wires), Picture(diagram).labels))[
        "planner.pos -> law.mu_d"] == "$q_d$"
    assert Notation(diagram).signal("planner", "pos") == "q_d"
