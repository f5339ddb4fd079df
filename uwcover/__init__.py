"""uwcover: build 3D underwater sensor networks without sensing holes, and check them.

The deployment engine is the paper's Algorithm 1 (Kim, Appl. Sci. 2021, 11, 4293); the
independent verifier lives in the sibling package :mod:`verify`.
"""
__version__ = "0.1.0"
