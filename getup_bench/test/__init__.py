"""Test kits for getup-bench tasks (``getup_bench.test.api_test``), like ``pettingzoo.test``."""

from getup_bench.test.api_test import APITestError, api_test, vector_api_test

__all__ = ["APITestError", "api_test", "vector_api_test"]
