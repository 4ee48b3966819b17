"""Re-identification metrics of a robot's cluster store against the HIL ground truth.

Pure: standard library and numpy only. See ``docs/metrics.md`` for the exact definitions.
"""
