"""The framework core: the block contract, the port graph and the compiled Diagram.

It knows no robot, no file format, no backend and no plotting.
"""
