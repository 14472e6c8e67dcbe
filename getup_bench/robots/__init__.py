"""Robots: the canonical contract, the built-in parametric library and the morphology sampler."""

from getup_bench.robots.loader import load

__all__ = ["load"]
