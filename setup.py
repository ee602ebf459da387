"""Build hook: a wheel (``pip install .``) carries the dashboard's front end and the shipped agents.

They live at the top of the repository (``static/``, ``agents/``), outside any package; ``build_py``
copies them into the built ``app`` package as ``app/_static`` and ``app/_agents``, where
``app.settings`` finds them when the repository's own folders are not there. An editable install
(``pip install -e .``, what setup.sh does) reads the repository's folders directly.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
#: repository folder -> its place in the built ``app`` package
BUNDLED = {"static": "_static", "agents": "_agents"}


class BuildWithData(build_py):
    def run(self):
        super().run()
        if self.editable_mode:
            return
        for source, target in BUNDLED.items():
            out = Path(self.build_lib) / "app" / target
            if out.exists():
                shutil.rmtree(out)
            shutil.copytree(ROOT / source, out, ignore=shutil.ignore_patterns("__pycache__", "*.tmp", ".*"))


setup(cmdclass={"build_py": BuildWithData})
