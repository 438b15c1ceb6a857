"""hydrolog's packaged recipes (installed as ``hydrolog._recipes``; see hydrolog/recipes.py).

This file only makes the folder a package, so that a wheel, an sdist and an editable install
all carry it and :func:`importlib.resources.files` finds it.  The recipes are the TOML and DBC
files in the sub-folders.
"""
