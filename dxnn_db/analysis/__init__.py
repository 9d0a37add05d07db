"""Reading runs back: what the inspection commands (`status`, `lineage`, `report`, `sql`, `eval`,
`db check`, `bench` tables) show. Every module reads rows (or takes plain data) and returns plain
data or writes a file; none changes a population. By job:

Reading the database
- queries.py — the finders (population by name, agent by reference, champion) and lineage walks
- ready.py — the shipped views' descriptions and the named, parameterised ready queries
- sql.py — `dxnn sql`: one read-only statement, never a write
- status.py — `dxnn list` / `status`: one row per population, one population's detail
- steady.py — a steady-state (Flatland) run per species: world_stat, lives, champion, dead pool
- report.py — results per run and summarised over a batch (the benchmarks' tables)
- flatland.py — the paper's §8 experiments over many runs (Figs 11-16, the claims' table)
- check.py — `dxnn db check`: every genotype invariant, each violation named
- retest.py — `dxnn eval`'s subject: a stored agent or a file, with what was claimed for it
- downgrade.py — what `dxnn db downgrade` would drop (a dry run, rolled back)
- fitness_curves.py — a batch's fitness per generation as curves against evaluations (T-maze)
- modularity.py — Newman's Q of a network's best split (numpy only: a leaf floor)

Turning it into text and pictures
- tables.py — plain-text tables for the terminal
- tuples.py — a genotype as the paper's tuples
- paper.py — the paper's published figures, printed beside ours
- phylogeny.py — the family tree in the ALife Data Standards phylogeny CSV
- plots.py — charts of runs (fitness, size, diversity, operators, batches) and figure helpers
- trees.py — charts of descent: an agent's lineage, a population's family tree
- network_layout.py — where a network's elements sit (pure: columns, order, edges)
- drawing.py — a network drawn (PNG/SVG/PDF) from its layout, or written as DOT
- substrate_drawing.py — a substrate core: its CPPN, its decoded weights, a sample output
- retina_drawing.py — a retina substrate where its neurodes sit, coloured by community
- run_report.py — `dxnn report`: one run's figures and its page
- html_report.py — the self-contained HTML page of a report

The drawing modules need the `plot` extra (matplotlib, Pillow), imported inside their functions.
"""
