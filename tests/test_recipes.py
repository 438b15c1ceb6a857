"""hydrolog/recipes.py: a path always works; a name is looked up in the caller's folders, then
HYDROLOG_RECIPES, then the packaged recipes; `hydrolog recipes` lists and copies them."""

import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from hydrolog import recipes
from hydrolog.cli.main import cli
from hydrolog.errors import ConfigError
from hydrolog.io.channelmap import load_channel_map
from hydrolog.rig import load_rig
from hydrolog.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


def _user_rig(folder: Path, name="myrig", mass_factor=2.0) -> Path:
    """A copy of the packaged lab4dof with its first link mass_factor times as heavy, as ``rigs/<name>.toml``."""
    text = recipes.default("rigs", "lab4dof").read_text()
    rig = load_rig(recipes.default("rigs", "lab4dof"))
    m = rig.joints[0].link.mass
    assert f"mass = {m}" in text
    (folder / "rigs").mkdir(parents=True, exist_ok=True)
    out = folder / "rigs" / f"{name}.toml"
    out.write_text(text.replace(f"mass = {m}", f"mass = {m * mass_factor}", 1))
    return out


def test_packaged_recipes_are_the_repository_folder():
    # a source tree (plain or editable) reads its own recipes/; the wheel test checks the installed case
    assert recipes.RECIPES == (REPO / "recipes").resolve()
    assert recipes.label(recipes.default("scenarios", "paper_p2p")) == str(Path("recipes/scenarios/paper_p2p.toml"))


def test_an_installed_hydrolog_finds_the_same_folder_with_importlib_resources():
    # editable install (CI): the finder maps hydrolog._recipes onto recipes/; a bare PYTHONPATH
    # run has no such package and reads recipes/ beside the package (the wheel: tests/test_packaging.py)
    import importlib.resources
    import importlib.util

    import hydrolog

    spec = importlib.util.find_spec("hydrolog._recipes")
    if spec is None or spec.origin is None:
        pytest.skip("hydrolog is not installed here (PYTHONPATH run): no hydrolog._recipes package")
    if Path(spec.origin).resolve().parents[1] != Path(hydrolog.__file__).resolve().parents[1]:
        pytest.skip("the installed hydrolog._recipes belongs to another tree than the hydrolog running")
    assert Path(str(importlib.resources.files("hydrolog._recipes"))).resolve() == recipes.RECIPES


def test_a_path_always_wins_and_a_missing_name_says_where_it_looked(tmp_path):
    p = _user_rig(tmp_path)
    assert load_rig(p).source == str(p)
    with pytest.raises(ConfigError, match=r"nosuch: no such rig file \(not a file, nor a name in .*known: .*lab4dof"):
        load_rig("nosuch")
    with pytest.raises(ConfigError, match=r"absent\.toml: no such rig file \(no such file\)"):
        load_rig(tmp_path / "absent.toml")


def test_user_folders_come_before_the_packaged_ones(tmp_path, monkeypatch):
    first, second = tmp_path / "a", tmp_path / "b"
    _user_rig(second, "lab4dof", 3.0)
    monkeypatch.setenv(recipes.ENV, os.pathsep.join([str(first), str(second)]))
    assert recipes.resolve("lab4dof", "rigs") == second / "rigs" / "lab4dof.toml"
    _user_rig(first, "lab4dof", 2.0)
    assert recipes.resolve("lab4dof", "rigs") == first / "rigs" / "lab4dof.toml"
    m0 = load_rig(recipes.default("rigs", "lab4dof")).joints[0].link.mass
    assert load_rig("lab4dof").joints[0].link.mass == pytest.approx(2 * m0)
    # an explicit search folder comes before the environment's
    third = tmp_path / "c"
    _user_rig(third, "lab4dof", 4.0)
    assert recipes.resolve("lab4dof", "rigs", search=[third]) == third / "rigs" / "lab4dof.toml"
    rows = [r for r in recipes.known() if r.kind == "rigs" and r.name == "lab4dof"]
    assert [r.shadowed for r in rows] == [False, True, True]


def test_maps_and_dbc_go_through_the_same_lookup(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    text = recipes.default("maps", "can_default").read_text()
    (tmp_path / "maps" / "mycan.toml").write_text(text.replace('name = "can_default"', 'name = "mycan"'))
    monkeypatch.setenv(recipes.ENV, str(tmp_path))
    cmap = load_channel_map("mycan")
    assert cmap.source == str(tmp_path / "maps" / "mycan.toml")
    assert cmap.dbc_path() == recipes.default("dbc", "lab4dof")
    assert load_channel_map("ros_default").source == str(recipes.default("maps", "ros_default"))
    with pytest.raises(ConfigError, match="no_such_map: no such channel map"):
        load_channel_map("no_such_map")


def test_cli_recipes_option_reaches_the_library_and_is_undone(tmp_path):
    _user_rig(tmp_path, "lab4dof", 2.0)
    before = os.environ.get(recipes.ENV)
    base = CliRunner().invoke(cli, ["rig", "urdf", "lab4dof"])
    mine = CliRunner().invoke(cli, ["--recipes", str(tmp_path), "rig", "urdf", "lab4dof"])
    assert base.exit_code == 0 and mine.exit_code == 0, mine.output
    assert base.output != mine.output
    assert os.environ.get(recipes.ENV) == before
    res = CliRunner().invoke(cli, ["--recipes", str(tmp_path / "absent"), "recipes"])
    assert res.exit_code == 2


def test_recipes_lists_every_kind_with_its_origin(tmp_path):
    _user_rig(tmp_path)
    res = CliRunner().invoke(cli, ["--recipes", str(tmp_path), "recipes", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert [s["origin"] for s in d["search_path"]][-1] == "packaged"
    kinds = {r["kind"] for r in d["recipes"]}
    assert kinds == set(recipes.KINDS)
    mine = [r for r in d["recipes"] if r["name"] == "myrig"]
    assert mine and mine[0]["origin"] == str(tmp_path.resolve())
    n_files = sum(1 for k, suf in recipes.KINDS.items() for _ in (REPO / "recipes" / k).glob(f"*{suf}"))
    assert sum(r["origin"] == "packaged" for r in d["recipes"]) == n_files
    text = CliRunner().invoke(cli, ["recipes"]).output
    assert "rigs:" in text and "lab4dof" in text and "packaged" in text


def test_copy_writes_kind_folder_and_never_overwrites_without_force(tmp_path):
    res = CliRunner().invoke(cli, ["recipes", "copy", "paper_p2p", str(tmp_path)])
    assert res.exit_code == 0, res.output
    out = tmp_path / "scenarios" / "paper_p2p.toml"
    assert res.output.strip() == str(out)
    assert out.read_text() == recipes.default("scenarios", "paper_p2p").read_text()
    out.write_text(out.read_text().replace("duration", "duration", 1) + "\n# mine\n")
    mine = out.read_text()
    again = CliRunner().invoke(cli, ["recipes", "copy", "paper_p2p", str(tmp_path)])
    assert again.exit_code == 1 and "exists (pass --force" in again.output
    assert out.read_text() == mine
    forced = CliRunner().invoke(cli, ["recipes", "copy", "scenarios/paper_p2p", str(tmp_path), "--force"])
    assert forced.exit_code == 0 and out.read_text() != mine
    # the copy is found by name through --recipes
    assert load_scenario(recipes.resolve("paper_p2p", "scenarios", search=[tmp_path])).name == "paper_p2p"


def test_copy_names_clashes_and_unknowns(tmp_path):
    res = CliRunner().invoke(cli, ["recipes", "copy", "lab4dof", str(tmp_path)])
    assert res.exit_code == 1 and "rigs/lab4dof, dbc/lab4dof" in res.output
    res = CliRunner().invoke(cli, ["recipes", "copy", "nothing_here", str(tmp_path)])
    assert res.exit_code == 1 and "no such recipe" in res.output
    res = CliRunner().invoke(cli, ["recipes", "copy", "dbc/lab4dof", str(tmp_path / "new" / "mine")])
    assert res.exit_code == 0 and (tmp_path / "new" / "mine" / "dbc" / "lab4dof.dbc").is_file()
    (tmp_path / "file").write_text("")
    res = CliRunner().invoke(cli, ["recipes", "copy", "dbc/lab4dof", str(tmp_path / "file")])
    assert res.exit_code in (1, 2) and "file" in res.output
