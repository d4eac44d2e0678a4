"""The optional extras of the distribution, and the one-line error a command gives when it
needs one that is not installed.

``pip install 'pile-task[operate]'`` adds the operator page's web server, ``[ray]`` the Ray
backend, ``[offline]`` Minari (``pile dataset export``), ``[docs]`` the documentation build,
``[test]`` the test suite's tools.
"""

from __future__ import annotations

import importlib

__all__ = ["EXTRAS", "MissingExtraError", "require_extra"]

#: extra -> the modules it provides that the commands import
EXTRAS: dict[str, tuple[str, ...]] = {"operate": ("fastapi", "uvicorn"), "ray": ("ray",), "docs": ("mkdocs",),
                                       "offline": ("minari", "h5py")}


class MissingExtraError(ImportError):
    """A command or option needs an optional extra that is not installed."""


def require_extra(extra: str, needed_for: str) -> None:
    """Import the modules of ``extra``, or raise one line that names the extra to install.

    Raises
    ------
    MissingExtraError
        ``"<needed_for> needs the optional extra 'operate': pip install 'pile-task[operate]'
        (no module named 'fastapi')"``.
    ValueError
        For an extra that does not exist.
    """
    if extra not in EXTRAS:
        raise ValueError(f"expected an extra in {sorted(EXTRAS)}, got {extra!r}")
    for module in EXTRAS[extra]:
        try:
            importlib.import_module(module)
        except ImportError as err:
            raise MissingExtraError(f"{needed_for} needs the optional extra {extra!r}: pip install "
                                    f"'pile-task[{extra}]' (no module named {err.name or module!r})") from None
