"""`dxnn show --png` of a substrate agent stored as rows: its CPPN, its decoded weights and its
output for a sample input, three files (docs/substrate.md, "Pictures")."""

from __future__ import annotations

from PIL import Image
from substrate_genotypes import add_agents, image_substrate, substrate_genotype, xor_population

from dxnn_db.store import open_store


def test_show_draws_a_substrate_agent_as_three_pictures(dxnn_inprocess, tmp_path):
    url = f"sqlite:///{tmp_path / 's.sqlite'}"
    store = open_store(url)
    with store.transaction() as session:
        population = xor_population(session)
        add_agents(
            session, population, [image_substrate("xor-1/100"), substrate_genotype("xor-1/101")]
        )
    store.dispose()
    png = tmp_path / "agent.png"
    result = dxnn_inprocess("show", "xor-1/100", "--png", str(png), "--db", url)
    assert result.returncode == 0, result.stderr
    written = [png, tmp_path / "agent-weights.png", tmp_path / "agent-activation.png"]
    assert result.stdout.strip() == f"drew xor-1/100 to {', '.join(map(str, written))}"
    for path in written:
        with Image.open(path) as image:
            assert image.format == "PNG" and image.size[0] >= 800
    no_geo = tmp_path / "xor.png"
    result = dxnn_inprocess("show", "xor-1/101", "--png", str(no_geo), "--db", url)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "xor-weights.png").exists()
    assert not (tmp_path / "xor-activation.png").exists()


def test_the_report_of_a_population_with_a_substrate_champion_has_its_pictures(
    dxnn_inprocess, tmp_path
):
    from sqlalchemy import update

    from dxnn_db.models import Agent

    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    store = open_store(url)
    with store.transaction() as session:
        population = xor_population(session)
        add_agents(session, population, [image_substrate("xor-1/100")])
        session.execute(update(Agent).where(Agent.serial == 100).values(fitness=1e6))
    store.dispose()
    result = dxnn_inprocess("report", "xor-1", "-o", str(tmp_path / "report"), "--db", url)
    assert result.returncode == 0, result.stderr
    for name in ("champion.png", "champion-weights.png", "champion-activation.png"):
        assert (tmp_path / "report" / name).stat().st_size > 10_000
    page = (tmp_path / "report" / "index.html").read_text()
    assert "CPPN (a substrate core), xor-1/100" in page
