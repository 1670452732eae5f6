"""Validation of the finite element solutions against the asymptotic theory, one module per section.

Run one section with ``python3 -m validation.<section> [--quick] [--output DIR]`` from the
repository root, or all of them with ``fem-chute validate [--quick]`` (``validation.run.run_all``).
"""
