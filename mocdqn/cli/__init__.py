"""The ``mocdqn`` command line (:func:`main`); ``python -m mocdqn.cli`` runs it too."""
from .main import main

__all__ = ["main"]
