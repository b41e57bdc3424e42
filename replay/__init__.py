"""Replay of logged robot motion through the identified plant, the stabilizer and a Kalman-filtered
sensor model: predicted tracking error, verdict, validation and reports.
"""

__all__: list[str] = []
