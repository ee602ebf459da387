"""The installed version of mocdqn: every stored result and checkpoint records it."""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mocdqn")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0.0.0+unknown"
