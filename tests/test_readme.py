"""The README's Python examples run as a user runs them: each ```python block of README.md is
written to a temporary folder outside the source tree and run there by this environment's
Python in a fresh process, so that a block passes only through the installed package (no
relative path into the checkout, no module of the checkout found through the working
directory).  A block passes when it exits with code 0 -- its own ``assert`` statements check
it against independent facts of its geometry -- and prints exactly what its ``# ->`` comments
show.  The README itself stays within its line budget and lists every subcommand.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The README's line budget (room is left below it for sections to grow).
MAX_LINES = 220


def python_blocks() -> list[str]:
    """Every ```python block of README.md, in order."""
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"),
                      flags=re.S | re.M)


def shown_output(code: str) -> list[str]:
    """The lines a block says it prints (the text after ``# -> `` on each line)."""
    return [line.split("# -> ", 1)[1].strip() for line in code.splitlines() if "# -> " in line]


def test_readme_has_self_checking_examples():
    blocks = python_blocks()
    assert len(blocks) >= 4
    for code in blocks:
        assert re.search(r"^\s*assert ", code, flags=re.M), f"block without an assert:\n{code}"
        # scenes of the checkout are reached through the package data, never a relative path
        assert not re.search(r"""["'](\./)?(scenes|tests|benchmarks)/""", code), code


@pytest.mark.parametrize("index", range(len(python_blocks())))
def test_readme_example_runs_outside_the_source_tree(index, tmp_path):
    code = python_blocks()[index]
    script = tmp_path / f"readme_example_{index}.py"
    script.write_text(code, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["MPLBACKEND"] = "Agg"
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, f"README example {index} failed:\n{code}\n{run.stderr}"
    assert run.stdout.splitlines() == shown_output(code), run.stdout
    assert not (tmp_path / "out").exists()  # an example writes nothing where it runs


def test_readme_is_short_and_lists_every_subcommand():
    from ratmotion.cli.main import COMMANDS

    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_LINES
    section = re.search(r"^## Command line\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert section, "README.md has no '## Command line' section"
    for name in COMMANDS:
        assert re.search(rf"^\| `{name}` \| `ratmotion {name} ", section.group(1), flags=re.M), name
