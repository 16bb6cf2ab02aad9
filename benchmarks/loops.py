"""A feedback loop through N Gains, x' = -x: the diagram whose size the compile times follow."""


def loop(n: int, t_final: float = 1.0) -> dict:
    """x (an Integrator) -> g0 (gain -1) -> g1 ... g{n-1} (gain 1) -> x, RK4 at 1 ms."""
    blocks = {"x": {"type": "Integrator", "x0": [1.0]},
              **{f"g{i}": {"type": "Gain", "gain": -1.0 if i == 0 else 1.0} for i in range(n)}}
    wires = ["x -> g0", *(f"g{i} -> g{i + 1}" for i in range(n - 1)), f"g{n - 1} -> x"]
    return {"simulation": {"t_final": t_final, "dt": 0.001, "solver": "rk4"}, "blocks": blocks,
            "wires": wires}
