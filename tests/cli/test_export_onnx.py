"""`dxnn export --format onnx` and `dxnn_db.export_onnx` (docs/onnx.md): a stored agent or a
genotype file to an ONNX file that onnxruntime steps like the runtime; clear refusals."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import dxnn_db
from dxnn_db.errors import UserError

CHAMPION = Path(__file__).parents[1] / "runtime" / "champions" / "xor-1.json"


@pytest.fixture
def stored(tmp_path, dxnn_inprocess) -> tuple[str, str]:
    """(database URL, agent reference) of the XOR champion imported into a fresh database."""
    url = f"sqlite:///{tmp_path}/d.sqlite"
    result = dxnn_inprocess("import", str(CHAMPION), "--population", "champs", "--db", url)
    assert result.returncode == 0, result.stderr
    return url, result.stdout.split(" as ")[-1].strip()


def test_export_format_onnx_steps_like_the_runtime(tmp_path, stored, dxnn_inprocess):
    ort = pytest.importorskip("onnxruntime")
    url, reference = stored
    path = tmp_path / "champion.onnx"
    result = dxnn_inprocess("export", reference, "--format", "onnx", "-o", str(path), "--db", url)
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"wrote {reference} to {path}\n"
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    meta = session.get_modelmeta()
    assert meta.custom_metadata_map["agent"] == reference
    assert meta.custom_metadata_map["scape"] == "xor"
    assert meta.custom_metadata_map["dxnn_db"] == dxnn_db.__version__
    assert f"agent {reference}" in meta.description
    assert "fitness unknown" in meta.description  # imported: not evaluated yet
    assert [i.name for i in session.get_inputs()] == ["xor_input", "state_outputs"]
    network = dxnn_db.load(reference, db=url)
    state = {
        k: np.array(v) for k, v in json.loads(meta.custom_metadata_map["dxnn.reset_state"]).items()
    }
    for x in ([1.0, -1.0], [0.3, 0.2], [-1.0, -1.0]):
        output, next_outputs = session.run(None, {"xor_input": np.array(x), **state})
        state = {"state_outputs": next_outputs}
        np.testing.assert_allclose(output, network.step(x), rtol=1e-12, atol=1e-12)
    # the Python call writes the same file, from the database or from the genotype file
    again = dxnn_db.export_onnx(reference, tmp_path / "again.onnx", db=url)
    assert again.read_bytes() == path.read_bytes()
    from_file = dxnn_db.export_onnx(CHAMPION, tmp_path / "file.onnx")
    file_meta = ort.InferenceSession(str(from_file)).get_modelmeta().custom_metadata_map
    assert file_meta["agent"] == "xor-1/81"  # the file's source
    assert float(file_meta["fitness"]) == json.loads(CHAMPION.read_text())["source"]["fitness"]


def test_without_the_extra_one_line_names_it(tmp_path, stored, dxnn_inprocess, monkeypatch):
    url, reference = stored
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "onnx" else real(name, *a)
    )
    path = tmp_path / "champion.onnx"
    result = dxnn_inprocess("export", reference, "--format", "onnx", "-o", str(path), "--db", url)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "pip install 'dxnn_db[onnx]'" in result.stderr
    assert not path.exists()
    with pytest.raises(UserError, match=r"pip install 'dxnn_db\[onnx\]'"):
        dxnn_db.export_onnx(CHAMPION, path)


def test_refusals_before_any_work(tmp_path, stored, dxnn_inprocess):
    pytest.importorskip("onnx")
    url, reference = stored
    missing = str(tmp_path / "no" / "f.onnx")
    result = dxnn_inprocess("export", reference, "--format", "onnx", "-o", missing, "--db", url)
    assert result.returncode == 2 and "does not exist" in result.stderr
    result = dxnn_inprocess("export", reference, "--format", "tflite", "-o", "f", "--db", url)
    assert result.returncode == 2 and "tflite" in result.stderr


def test_a_substrate_core_without_its_substrate_is_refused_in_one_line(tmp_path):
    pytest.importorskip("onnx")
    document = json.loads(CHAMPION.read_text())
    document["core"]["kind"] = "substrate"
    file = tmp_path / "substrate.json"
    file.write_text(json.dumps(document))
    with pytest.raises(UserError, match=r"\$\.core\.substrate is missing"):
        dxnn_db.export_onnx(file, tmp_path / "s.onnx")
    assert not (tmp_path / "s.onnx").exists()


@pytest.mark.parametrize("mode", ["neuronself_recurrent, abcn", "jordan_recurrent, iterative"])
def test_a_stored_plastic_substrate_exports_and_steps_like_the_runtime(
    tmp_path, dxnn_inprocess, mode
):
    """A plastic substrate agent as rows: its file carries every link's weight as state, and
    fed back it steps as `dxnn_db.load` does (docs/onnx.md, "Substrate cores")."""
    ort = pytest.importorskip("onnxruntime")
    from substrate_genotypes import MODE_SUBSTRATES, add_agents, substrate_genotype, xor_population

    from dxnn_db.store import open_store

    url = f"sqlite:///{tmp_path / 's.sqlite'}"
    store = open_store(url)
    with store.transaction() as session:
        population = xor_population(session)
        add_agents(session, population, [substrate_genotype("xor-1/100", **MODE_SUBSTRATES[mode])])
    store.dispose()
    path = tmp_path / "plastic.onnx"
    result = dxnn_inprocess("export", "xor-1/100", "--format", "onnx", "-o", str(path), "--db", url)
    assert result.returncode == 0, result.stderr
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    meta = session.get_modelmeta().custom_metadata_map
    assert meta["dxnn.substrate_plasticity"] == mode.split(", ")[1]
    state = {k: np.array(v) for k, v in json.loads(meta["dxnn.reset_state"]).items()}
    assert set(state) == {"state_outputs", "state_weights"}
    network = dxnn_db.load("xor-1/100", db=url)
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = rng.uniform(-1, 1, 2)
        output, *after = session.run(None, {"xor_input": x, **state})
        state = dict(zip(("state_outputs", "state_weights"), after, strict=True))
        np.testing.assert_allclose(output, network.step(x), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(state["state_weights"], network.state.w, rtol=1e-12, atol=1e-12)
