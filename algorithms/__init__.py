"""Pure calibration math: arrays in, frozen dataclasses out.

scipy is imported whole and its functions named in full (`scipy.linalg.polar`): scipy loads a
submodule when it is first used, so the commands that fit and simulate nothing (`sessions`,
`check`, `export`) start in half the time. tests/test_layout.py keeps it so.
"""
