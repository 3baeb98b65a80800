"""squirm: fictitious-domain finite elements for 2D Stokesian squirmers."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("squirm")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+src"
