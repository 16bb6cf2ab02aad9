"""The diagram file format: YAML with line marks, the restricted evaluator, building."""
