"""squirm: fictitious-domain finite elements for 2D Stokesian squirmers."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("squirm")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+src"


def load(path):
    """A run file as numpy arrays: positions, orientations, velocities, times, eta_app and the
    parameters (``squirm.io.run``; docs/usage.md#reading-runs-in-python)."""
    from .io import load as _load

    return _load(path)
