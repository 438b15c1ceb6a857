"""Build glue that pyproject.toml cannot express: the repository's top-level ``recipes/`` folder
is installed as the package ``hydrolog._recipes`` (its package data), beside the packages found
under ``hydrolog/``.  Everything else is in pyproject.toml; see docs/design.md, "Recipes".
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["hydrolog", "hydrolog.*"]) + ["hydrolog._recipes"],
    package_dir={"hydrolog._recipes": "recipes"},
    package_data={"hydrolog._recipes": ["*/*.toml", "*/*.dbc"]},
    # the data folders are named by package_data alone (not scanned as would-be packages)
    include_package_data=False,
)
