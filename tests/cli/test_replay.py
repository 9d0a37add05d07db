"""`dxnn replay`: exported genotypes dropped into a fresh Flatland world, rendered to a GIF."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image

from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import seed_genotype
from dxnn_db.portable import document
from dxnn_db.sims.flatland.config import ACTUATORS, SENSORS
from dxnn_db.sims.registry import Port, ScapeSpec

FLATLAND_PORTS = ScapeSpec(
    "replay-test", tuple(Port(*p) for p in SENSORS), tuple(Port(*p) for p in ACTUATORS)
)


def _robot_file(tmp_path, name: str, seed: int, scape: str = "replay-test"):
    genotype = seed_genotype(FLATLAND_PORTS, resolve("xor"), np.random.default_rng(seed), name)
    file = tmp_path / f"{name}.json"
    file.write_text(
        json.dumps(
            document(
                genotype, scape=scape, scape_options={}, weight_clamp=31.4, source={}, history=[]
            ),
            indent=1,
        )
    )
    return file


def test_replay_renders_the_robots_of_the_files(dxnn_inprocess, tmp_path):
    prey, predator = _robot_file(tmp_path, "prey", 1), _robot_file(tmp_path, "hunter", 2)
    gif = tmp_path / "replay.gif"
    result = dxnn_inprocess(
        "replay", "--prey", str(prey), "--prey", str(prey), "--predator", str(predator),
        "--steps", "40", "--every", "4", "--rays", "--poison", "3", "-o", str(gif),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "wrote 11 frames (40 steps)" in result.stdout
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames == 11
        image.seek(5)
        colours = {c for _, c in image.convert("RGB").getcolors(1 << 16)}
    assert (40, 90, 220) in colours and (215, 40, 40) in colours  # prey blue, predators red


def test_replay_without_robots_or_of_another_morphology_is_one_line(dxnn_inprocess, tmp_path):
    empty = dxnn_inprocess("replay", "-o", str(tmp_path / "x.gif"))
    assert empty.returncode == 2 and "at least one genotype" in empty.stderr
    exported = dxnn_inprocess(
        "init", "xor", "--name", "x", "--db", f"sqlite:///{tmp_path}/d.sqlite"
    )
    assert exported.returncode == 0
    xor = tmp_path / "xor.json"
    assert (
        dxnn_inprocess(
            "export", "x/0", "-o", str(xor), "--db", f"sqlite:///{tmp_path}/d.sqlite"
        ).returncode
        == 0
    )
    wrong = dxnn_inprocess("replay", "--prey", str(xor), "-o", str(tmp_path / "x.gif"))
    assert wrong.returncode == 2 and "is not a Flatland robot" in wrong.stderr
    assert wrong.stderr.count("\n") == 1
    nowhere = dxnn_inprocess("replay", "--prey", str(xor), "-o", str(tmp_path / "no/x.gif"))
    assert nowhere.returncode == 2 and "does not exist" in nowhere.stderr
