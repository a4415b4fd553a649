"""Pure calibration math: arrays in, frozen dataclasses out."""
