"""Packaging beyond ``pyproject.toml``: the example cases (``cases/``) and the documentation
(``docs/``) ship inside the package, as the data-only packages ``spraysolver.cases`` and
``spraysolver.docs`` (``spraysolver example NAME DIR`` copies a case from there). Their files
are listed under ``[tool.setuptools.package-data]``; of their Python files only the
``__init__.py`` that makes each importable is installed (the scripts in ``docs/`` are tools of
the source tree)."""

from setuptools import find_namespace_packages, setup
from setuptools.command.build_py import build_py

DATA_PACKAGES = {"spraysolver.cases": "cases", "spraysolver.docs": "docs"}


class BuildPy(build_py):
    """``build_py`` that installs only ``__init__`` from the data-only packages."""

    def find_package_modules(self, package, package_dir):
        modules = super().find_package_modules(package, package_dir)
        if package in DATA_PACKAGES:
            return [m for m in modules if m[1] == "__init__"]
        return modules


setup(
    packages=[
        *find_namespace_packages(include=["spraysolver*"], exclude=["*.__pycache__"]),
        *DATA_PACKAGES,
    ],
    package_dir=DATA_PACKAGES,
    cmdclass={"build_py": BuildPy},
)
