"""docs/api.md's walkthrough, run as a new user would: every block of the section "From `pip
install` to a plot of your own problem", in order, in a fresh folder — the module written, the
Python blocks executed, each shell line run by the installed `dxnn` command (without PYTHONPATH)
— and what they promise checked: a solved run, a drawn plot, a resumed shell run that ends as the
Python one, `dxnn eval` of the champion, a report page."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from PIL import Image

DOCS = Path(__file__).resolve().parent.parent / "docs" / "api.md"
SECTION = "## From `pip install` to a plot of your own problem"
SET_UP = ("python3 -m venv", "pip install")  # the environment the tests already run in


def _blocks() -> list[tuple[str, str]]:
    text = DOCS.read_text()
    assert SECTION in text, f"docs/api.md has no section {SECTION!r}"
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```(python|sh)\n(.*?)```", section, flags=re.S)


def _png(path: Path) -> None:
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size[0] >= 300
        darkest, lightest = image.convert("L").getextrema()
        assert darkest < 100 and lightest > 200


def test_the_walkthrough_runs_from_install_to_plot(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("DXNN_DB", raising=False)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DXNN_DB")}
    bin_dir = Path(sys.executable).parent
    namespace: dict = {"__name__": "walkthrough"}
    shell: list[subprocess.CompletedProcess] = []
    set_up = []
    for kind, block in _blocks():
        first = block.splitlines()[0]
        if kind == "python" and (match := re.fullmatch(r"# (\w+)\.py", first)):
            (tmp_path / f"{match[1]}.py").write_text(block)
        elif kind == "python":
            exec(compile(block, "docs/api.md walkthrough", "exec"), namespace)  # noqa: S102
        else:
            for line in block.splitlines():
                command = line.split("  #")[0].strip()
                if not command:
                    continue
                if command.startswith(SET_UP):
                    set_up.append(command)
                    continue
                words = shlex.split(command)
                assert words[0] == "dxnn", command
                done = subprocess.run(
                    [str(bin_dir / "dxnn"), *words[1:]],
                    cwd=tmp_path,
                    env=env,
                    capture_output=True,
                    text=True,
                    timeout=600,
                )
                assert done.returncode == 0, (command, done.stderr)
                shell.append(done)
    # the two set-up lines: a venv, and the install with the pictures' extra
    assert len(set_up) == 2 and "[plot]" in set_up[1]
    walk = namespace["walk"]
    assert walk.solved and walk.champion.reference.startswith("walk/")
    assert namespace["curve"] and namespace["curve"][-1][0] == walk.evaluations
    _png(tmp_path / "walk.png")
    ran, resumed, evaluated, report, evaluated_walk, lineage = shell
    assert "stopped at the generation limit" in ran.stdout
    # resumed with a larger limit, it ends as the Python run (same seed, same function)
    assert f"after {walk.evaluations:,} evaluations" in resumed.stdout
    assert f"champion shell-walk/{walk.champion.serial}:" in resumed.stdout
    assert "on function:my_fitness:xor_fitness" in evaluated.stdout
    assert "solved" in evaluated.stdout and "as stored" in evaluated.stdout
    assert (tmp_path / "shell-walk-report" / "index.html").is_file()
    _png(tmp_path / "shell-walk-report" / "champion.png")
    assert f"{walk.champion.reference} on function:my_fitness:xor_fitness" in evaluated_walk.stdout
    _png(tmp_path / "walk-lineage.png")
    assert "solved" in capsys.readouterr().out
    sys.modules.pop("my_fitness", None)
