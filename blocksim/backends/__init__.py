"""Backends that run a compiled diagram's loop: the numpy loop is in the framework; fused code here."""
