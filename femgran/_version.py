"""femgran's version, read from the installed package's metadata."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("femgran")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"
