"""The engines that run a diagram's plan: numpy (the reference) and fused (compiled)."""
