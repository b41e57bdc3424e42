"""The PPF + PI stabilizer: sensor transform, control law, discretization, tuning, loop analysis, export.

Never reads logs.
"""

__all__: list[str] = []
