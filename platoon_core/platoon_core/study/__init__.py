"""What runs are for: each run's metrics, the exact step metrics, the scaling fits, the paper's claims and
their verdicts, the reports and their figures, and the sweep that runs a grid of points.
"""
