"""Study runner: a recipe's ``kind`` names the module that runs it.

``run_study(recipe, out_dir)`` reads ``recipes/studies/*.toml`` (or any path), looks its
``kind`` up in :data:`KINDS` ("module:function") and calls ``function(recipe_dict, out_dir,
jobs)``, which writes ``<kind>.md``, a self-contained ``<kind>.html``, ``<kind>.json`` and its
figures into ``out_dir`` through the report code (:mod:`hydrolog.studies.output`) and returns
the summary dict.
Estimation kinds live in :mod:`hydrolog.studies.estimation`; controller kinds are added by
the DIARC engineer (one line each).
"""

from __future__ import annotations

import importlib
from pathlib import Path

from hydrolog import recipes
from hydrolog.errors import ConfigError

#: kind -> "module:function"
KINDS: dict[str, str] = {
    "table3": "hydrolog.studies.estimation:run_table3",
    "load_changes": "hydrolog.studies.estimation:run_load_changes",
    "handling": "hydrolog.studies.estimation:run_handling",
    "controllers": "hydrolog.studies.controllers:run_controllers",
    "handling_tracking": "hydrolog.studies.controllers:run_handling_tracking",
    "controllers_rigs": "hydrolog.studies.controllers:run_controllers_rigs",
}


def load_recipe(path_or_name) -> dict:
    """Read a study recipe (a path, or a name in recipes/studies); it must have ``kind``."""
    data, p = recipes.read_toml(path_or_name, "studies", "study recipe")
    kind = data.get("kind")
    if kind not in KINDS:
        raise ConfigError(f"{p}: 'kind' must be one of {', '.join(sorted(KINDS))}, got {kind!r}")
    data["_source"] = str(p)
    return data


def run_study(path_or_name, out_dir, jobs: int = 2, on_run=None) -> dict:
    """Run the study of a recipe into ``out_dir`` (created); returns its summary dict.
    ``on_run(done, total, job)`` is called after each simulated run (progress)."""
    recipe = load_recipe(path_or_name)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mod, attr = KINDS[recipe["kind"]].split(":")
    fn = getattr(importlib.import_module(mod), attr)
    return fn(recipe, out, jobs, on_run=on_run)
