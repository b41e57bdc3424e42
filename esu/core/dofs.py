"""Names of the unit's two degrees of freedom.

``tau`` is the translation along the tool axis [m] (input: generalized force ``F_l + F_r`` [N]),
``phi`` the rotation about z [rad] (input: moment ``r_a (F_l - F_r)`` [N m]).
"""

from __future__ import annotations

from esu.core.errors import EsuValueError

__all__ = ["DOFS", "check_dof"]

#: The degrees of freedom, in the toolkit's fixed order (arrays with a DOF axis use it).
DOFS: tuple[str, str] = ("tau", "phi")


def check_dof(name: object, error: type[Exception] = EsuValueError) -> str:
    """Return ``name`` if it is one of :data:`DOFS`; raise ``error`` naming the valid ones else."""
    if name not in DOFS:
        raise error(f"DOF must be one of {list(DOFS)}; found {name!r}")
    return name  # type: ignore[return-value]
