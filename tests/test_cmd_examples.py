"""``ratmotion examples DIR``: the bundled scenes and meshes as package data, copied out and
runnable from any directory."""

from __future__ import annotations

import fnmatch
import json
import tomllib
from pathlib import Path

from ratmotion.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"


def _bundled() -> set[str]:
    files = {p.name for p in SCENES.glob("*.toml")} | {"README.md"}
    return (files | {f"meshes/{p.name}" for p in (SCENES / "meshes").iterdir()
                     if p.suffix in (".stl", ".obj")}
            | {f"fourbar/{p.name}" for p in (SCENES / "fourbar").glob("*.toml")})


def test_package_data_covers_every_bundled_scene_and_mesh():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert conf["package-dir"]["ratmotion.examples"] == "scenes"
    assert "ratmotion.examples" in conf["packages"]
    patterns = conf["package-data"]["ratmotion.examples"]
    assert all(any(fnmatch.fnmatch(f, p) for p in patterns) for f in _bundled())


def test_examples_copies_and_plans_from_any_directory(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["examples", "ex"]) == 0
    copied = {p.relative_to(tmp_path / "ex").as_posix() for p in (tmp_path / "ex").rglob("*")
              if p.is_file()}
    assert copied == _bundled()
    for rel in copied:
        assert (tmp_path / "ex" / rel).read_bytes() == (SCENES / rel).read_bytes()
    capsys.readouterr()
    # existing files are kept without --force: one line each, exit 2
    assert main(["examples", "ex"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == len(copied) and all("exists (use --force" in line for line in err)
    assert main(["examples", "ex", "--force"]) == 0
    code = main(["plan", "ex/default.toml", "--out", "o", "--json"])
    capsys.readouterr()
    assert code == 0 and json.loads((tmp_path / "o" / "result.json").read_text())["verdict"] == "free"
    # the four-bar example runs too, and a batch of the folder does not take it for a scene
    assert main(["fourbar", "ex/fourbar/paper_like.toml", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["type"]
    from ratmotion.planning.batch.discovery import discover

    found = discover(["ex"])
    assert "ex/fourbar/paper_like.toml" not in found and "ex/default.toml" in found
    assert discover(["ex/fourbar/paper_like.toml"]) == ["ex/fourbar/paper_like.toml"]  # named


def test_example_paths_from_any_folder(tmp_path, monkeypatch):
    import pytest

    from ratmotion import examples
    from ratmotion.errors import InvalidInputError
    from ratmotion.planning import load_scene

    monkeypatch.chdir(tmp_path)
    assert set(examples.names()) == _bundled() - {"README.md"}
    for name in examples.names():
        assert examples.path(name).read_bytes() == (SCENES / name).read_bytes()
    assert load_scene(examples.path("plan_cluttered.toml")).plan is not None
    with pytest.raises(InvalidInputError, match="did you mean plan_cluttered.toml"):
        examples.path("plan_clutered.toml")
