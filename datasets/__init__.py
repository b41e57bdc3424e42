"""Truth simulator of UR10 + stabilization unit and the shipped example logs with their truth.
"""

__all__: list[str] = []
