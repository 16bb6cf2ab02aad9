"""A run's outcome: the traces of every kept signal at the samples, and the Result users get."""
