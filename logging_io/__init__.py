"""The ESU log: schema, MCAP writing and fast reading, salvage, checks and importers.

The only package that imports ``mcap``.
"""

__all__: list[str] = []
