"""The one place that finds and reads recipe files (rigs, scenarios, controllers, studies, maps, DBC...).

A recipe is given as a path or as a bare name.  A path that exists is always used as it is.  A
bare name (no suffix, no folder) is looked up as ``<dir>/<kind>/<name><suffix>`` in, first to
last:

1. the ``search`` folders a caller passes (the library's own argument);
2. the folders of the ``HYDROLOG_RECIPES`` environment variable (``os.pathsep``-separated), read
   at lookup time; the CLI's global ``--recipes DIR`` prepends to it for the command it runs and
   the worker processes it starts (:func:`prepended`), so no setting is held in a global;
3. the recipes that ship with hydrolog: package data of ``hydrolog._recipes``, read with
   :mod:`importlib.resources`.  ``pyproject.toml`` maps the repository's top-level ``recipes/``
   folder onto that package, so a wheel, an sdist and an editable install all carry that one
   folder; a source tree run without installing (``PYTHONPATH=.``) reads ``recipes/`` beside
   the ``hydrolog`` package it runs from (the same folder the editable finder maps).

A user folder has the packaged layout: ``rigs/``, ``scenarios/``, ``studies/``, ``controllers/``,
``estimators/``, ``live/``, ``maps/``, ``dbc/`` (:data:`KINDS`).  See ``docs/design.md``,
"Recipes".  Every failure is a :class:`ConfigError` that names the file.
"""

from __future__ import annotations

import os
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Iterator

from hydrolog.errors import ConfigError

#: the environment variable holding the user's recipe folders (os.pathsep-separated)
ENV = "HYDROLOG_RECIPES"

#: recipe kind (its sub-folder) -> file suffix
KINDS: dict[str, str] = {
    "rigs": ".toml", "scenarios": ".toml", "studies": ".toml", "controllers": ".toml",
    "estimators": ".toml", "live": ".toml", "maps": ".toml", "dbc": ".dbc",
}

#: what a packaged recipe's path is shown as in logs and reports (machine-independent)
PACKAGED_LABEL = "recipes"


@lru_cache(maxsize=1)
def packaged_dir() -> Path:
    """The folder of the recipes that ship with hydrolog.

    The source tree's ``recipes/`` beside the running ``hydrolog`` package when there is one
    (a checkout, installed editable or not), else the installed package data
    ``hydrolog._recipes`` found with :func:`importlib.resources.files`.
    """
    checkout = Path(__file__).resolve().parent.parent / "recipes"
    if (checkout / "__init__.py").is_file() and (checkout.parent / "pyproject.toml").is_file():
        return checkout
    import importlib.resources

    try:
        root = importlib.resources.files("hydrolog._recipes")
    except ModuleNotFoundError:   # a broken install: every lookup then says where it looked
        return Path(__file__).resolve().parent / "_recipes"
    if not isinstance(root, Path):   # a zipped install; pip never makes one
        raise ImportError(f"hydrolog's recipes are in {root}, not a folder: install hydrolog unzipped")
    return root.resolve()


#: the packaged recipes' folder (computed once per process)
RECIPES = packaged_dir()


def user_dirs(search: Iterable[str | os.PathLike] | None = None) -> tuple[Path, ...]:
    """The user's recipe folders, first to last: ``search``, then ``HYDROLOG_RECIPES``."""
    dirs = [Path(d) for d in (search or ())]
    dirs += [Path(d) for d in os.environ.get(ENV, "").split(os.pathsep) if d]
    return tuple(dirs)


def search_path(search=None) -> tuple[tuple[Path, str], ...]:
    """Every folder a name is looked up in, with where it comes from, first to last."""
    out = [(d, "--recipes / HYDROLOG_RECIPES") for d in user_dirs(search)]
    return tuple(out) + ((RECIPES, "packaged"),)


def _is_name(path_or_name) -> bool:
    p = Path(path_or_name)
    return not p.suffix and len(p.parts) == 1


def resolve(path_or_name, folder: str, suffix: str | None = None, search=None) -> Path:
    """The file a recipe argument means.

    Parameters
    ----------
    path_or_name : str or Path
        An existing file (used as it is), or a bare name looked up in ``folder`` of every
        directory of :func:`search_path`.
    folder : str
        The recipe kind, a key of :data:`KINDS` (``"rigs"``, ``"dbc"``, ...).
    suffix : str or None
        The file suffix of a name (default: the kind's).
    search : iterable of folders or None
        Folders tried before ``HYDROLOG_RECIPES`` and the packaged recipes.

    Returns the path as given when no folder has the name (the caller's open fails and
    :func:`find` / :func:`read_toml` say where they looked).
    """
    suffix = suffix or KINDS.get(folder, ".toml")
    p = Path(path_or_name)
    if p.exists() or not _is_name(path_or_name):
        return p
    for d, _ in search_path(search):
        cand = d / folder / f"{p.name}{suffix}"
        if cand.is_file():
            return cand
    return p


def _missing(path_or_name, folder: str, what: str, search=None) -> ConfigError:
    if not _is_name(path_or_name):
        return ConfigError(f"{path_or_name}: no such {what} (no such file)")
    names = sorted({r.name for r in known(search) if r.kind == folder})
    where = ", ".join(str(d / folder) for d, _ in search_path(search))
    return ConfigError(f"{path_or_name}: no such {what} (not a file, nor a name in {where}; "
                       f"known: {', '.join(names) or 'none'})")


def find(path_or_name, folder: str, what: str, search=None, suffix: str | None = None) -> Path:
    """:func:`resolve`, and the file must exist (else the ``no such <what>`` ConfigError)."""
    p = resolve(path_or_name, folder, suffix, search)
    if not p.is_file():
        raise _missing(path_or_name, folder, what, search)
    return p


def read_toml(path_or_name, folder: str, what: str, missing_hint: str = "",
              search=None) -> tuple[dict[str, Any], Path]:
    """Read a TOML recipe; returns (table, resolved path).

    Raises
    ------
    ConfigError
        ``<name>: no such <what>`` (with ``missing_hint``, or the known names), ``<path>: not
        valid TOML: ...``, or the operating system's error, each naming the file.
    """
    p = resolve(path_or_name, folder, ".toml", search)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh), p
    except FileNotFoundError:
        if missing_hint:
            raise ConfigError(f"{path_or_name}: no such {what}{missing_hint}") from None
        raise _missing(path_or_name, folder, what, search) from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err
    except OSError as err:
        raise ConfigError(f"{p}: {err}") from err


def default(folder: str, name: str) -> Path:
    """A packaged recipe's file (``default("controllers", "diarc")``), for built-in defaults."""
    return RECIPES / folder / f"{name}{KINDS.get(folder, '.toml')}"


def is_packaged(path) -> bool:
    """Whether ``path`` is one of the packaged recipes."""
    try:
        Path(path).resolve().relative_to(RECIPES)
        return True
    except (ValueError, OSError):
        return False


def label(path) -> str:
    """How a recipe's path is recorded in logs and reports: ``recipes/<kind>/<file>`` for a
    packaged one (the same on every machine and install), else the path as given."""
    try:
        rel = Path(path).resolve().relative_to(RECIPES)
    except (ValueError, OSError):
        return str(path)
    return str(Path(PACKAGED_LABEL) / rel)


# ----------------------------------------------------------------- listing and copying
@dataclass(frozen=True)
class Recipe:
    """One known recipe: kind (folder), name, file, origin (``packaged`` or its user folder),
    and whether an earlier folder of the search path shadows it."""

    kind: str
    name: str
    path: Path
    origin: str
    shadowed: bool = False


def known(search=None) -> list[Recipe]:
    """Every recipe on the search path, by kind then name, first folder first."""
    out: list[Recipe] = []
    seen: set[tuple[str, str]] = set()
    for d, origin in search_path(search):
        for kind, suffix in KINDS.items():
            sub = d / kind
            if not sub.is_dir():
                continue
            for f in sorted(sub.glob(f"*{suffix}")):
                key = (kind, f.stem)
                out.append(Recipe(kind, f.stem, f, "packaged" if origin == "packaged" else str(d),
                                  shadowed=key in seen))
                seen.add(key)
    order = {k: i for i, k in enumerate(KINDS)}
    return sorted(out, key=lambda r: (order[r.kind], r.name))


def lookup(name: str, search=None) -> Recipe:
    """The recipe a ``copy`` argument names: ``kind/name`` or a name unique across kinds."""
    kind, _, stem = name.rpartition("/")
    hits = [r for r in known(search) if not r.shadowed and r.name == stem and (not kind or r.kind == kind)]
    if kind and kind not in KINDS:
        raise ConfigError(f"{name}: no such recipe kind '{kind}' (kinds: {', '.join(KINDS)})")
    if not hits:
        raise ConfigError(f"{name}: no such recipe (see `hydrolog recipes`)")
    if len(hits) > 1:
        raise ConfigError(f"{name}: more than one recipe has this name; say which: "
                          + ", ".join(f"{r.kind}/{r.name}" for r in hits))
    return hits[0]


def copy_target(name: str, dest_dir, force: bool = False, search=None) -> tuple[Path, Path]:
    """Where recipe ``name`` goes when copied out to ``dest_dir``: ``dest_dir/<kind>/<file>``
    (so ``--recipes dest_dir`` finds it under its own name).  Returns (recipe file, target),
    the target's folder made; ``hydrolog recipes copy`` writes it (:mod:`hydrolog.io.atomic`,
    a layer above this one: docs/layers.md).

    Raises
    ------
    ConfigError
        Unknown or ambiguous name; ``dest_dir`` is a file; the file exists and not ``force``.
        A missing ``dest_dir`` is made.
    """
    r = lookup(name, search)
    dest_dir = Path(dest_dir)
    if dest_dir.exists() and not dest_dir.is_dir():
        raise ConfigError(f"{dest_dir}: not a folder")
    out = dest_dir / r.kind / r.path.name
    if out.resolve() == r.path.resolve():
        raise ConfigError(f"{out}: is the recipe itself; copy it somewhere else")
    if out.exists() and not force:
        raise ConfigError(f"{out}: exists (pass --force to overwrite it)")
    out.parent.mkdir(parents=True, exist_ok=True)
    return r.path, out


@contextmanager
def prepended(dirs: Iterable[str | os.PathLike]) -> Iterator[None]:
    """``HYDROLOG_RECIPES`` with ``dirs`` in front while the block runs (the CLI's ``--recipes``),
    restored afterwards; worker processes started inside inherit it."""
    dirs = [str(Path(d).resolve()) for d in dirs]
    if not dirs:
        yield
        return
    old = os.environ.get(ENV)
    os.environ[ENV] = os.pathsep.join(dirs + ([old] if old else []))
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = old
