"""dfem: discrete finite element simulation of impacts into beds of angular grains.

The engine lives in the compiled module :mod:`dfem._core` (Rust); everything
here describes scenes, runs them and analyses the results.
"""

__version__ = "0.1.0"
