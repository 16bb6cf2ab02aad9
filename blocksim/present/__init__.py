"""What a person sees: notation, layout and drawing of diagrams, plots, report, animation, catalogue."""
