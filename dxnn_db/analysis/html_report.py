"""A run's report as one self-contained HTML page: summary, configuration and figures.

The page is a single `index.html` with its CSS inline and its images embedded as base64 data URIs
(no scripts, no external resources), so it can be mailed, archived or opened offline as one file.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import UserError

MIME_TYPES = {
    ".png": "image/png",
    ".svg": "image/svg+xml",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".gif": "image/gif",
    ".webp": "image/webp",
}

CSS = """
:root { --ink: #1f2933; --muted: #616e7c; --line: #d9e2ec; --band: #f5f7fa; --accent: #2471a3; }
* { box-sizing: border-box; }
body { margin: 0; color: var(--ink); background: #fbfcfd; font-size: 15px; line-height: 1.5;
  font-family: system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
header { background: #1f3a56; color: #fff; padding: 28px 0 22px; }
header .wrap, main { max-width: 1120px; margin: 0 auto; padding: 0 28px; }
header h1 { margin: 0; font-size: 26px; font-weight: 600; letter-spacing: .2px; }
header p { margin: 4px 0 0; color: #c7d6e5; font-size: 13px; }
main { padding-top: 26px; padding-bottom: 48px; }
h2 { font-size: 17px; margin: 0 0 10px; color: #1f3a56; }
.tables { display: grid; grid-template-columns: repeat(auto-fit, minmax(340px, 1fr)); gap: 22px;
  align-items: start; }
.card { background: #fff; border: 1px solid var(--line); border-radius: 8px; padding: 16px 18px;
  box-shadow: 0 1px 2px rgba(16, 42, 67, .05); }
table { width: 100%; border-collapse: collapse; font-size: 14px; }
th, td { text-align: left; padding: 5px 8px; border-bottom: 1px solid var(--line);
  vertical-align: top; }
th { font-weight: 500; color: var(--muted); width: 45%; overflow-wrap: anywhere; }
td { font-variant-numeric: tabular-nums; overflow-wrap: anywhere; }
tr:nth-child(even) th, tr:nth-child(even) td { background: var(--band); }
tr:last-child th, tr:last-child td { border-bottom: 0; }
nav { margin: 26px 0 8px; }
nav ol { margin: 0; padding-left: 22px; columns: 2; column-gap: 32px; font-size: 14px; }
nav a { color: var(--accent); text-decoration: none; }
nav a:hover { text-decoration: underline; }
figure { margin: 22px 0 0; background: #fff; border: 1px solid var(--line); border-radius: 8px;
  padding: 16px; text-align: center; box-shadow: 0 1px 2px rgba(16, 42, 67, .05); }
figure img { max-width: 100%; height: auto; }
figcaption { margin-top: 8px; color: var(--muted); font-size: 14px; text-align: left; }
figcaption b { color: var(--ink); font-weight: 600; }
.empty { color: var(--muted); font-style: italic; }
.wide { margin-top: 22px; }
table.columns th { width: auto; }
@media print { header { background: none; color: var(--ink); } figure { break-inside: avoid; } }
"""


def _text(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple) and all(
        isinstance(v, str | int | float | bool) or v is None for v in value
    ):
        return ", ".join(_text(v) for v in value) if value else "(none)"
    if isinstance(value, Mapping | list | tuple):
        return json.dumps(value, sort_keys=True, default=str)
    return str(value)


def _flatten(values: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested settings as dotted keys, so a configuration reads as one two-column table."""
    rows: list[tuple[str, Any]] = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            rows.extend(_flatten(value, f"{name}."))
        else:
            rows.append((name, value))
    return rows


def _table(values: Mapping[str, Any]) -> str:
    rows = _flatten(values)
    if not rows:
        return '<p class="empty">nothing recorded</p>'
    body = "\n".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_text(v))}</td></tr>" for k, v in rows
    )
    return f"<table>\n{body}\n</table>"


def _columns(caption: str, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    head = "".join(f'<th scope="col">{html.escape(str(h))}</th>' for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_text(cell))}</td>" for cell in row) + "</tr>"
        for row in rows
    )
    if not rows:
        body = f'<tr><td class="empty" colspan="{len(header)}">none</td></tr>'
    return (
        f'<div class="card wide"><h2>{html.escape(caption)}</h2>'
        f'<table class="columns"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'
    )


def _data_uri(path: Path) -> str:
    mime = MIME_TYPES.get(path.suffix.lower())
    if mime is None:
        raise UserError(f"cannot embed {path}: use a {', '.join(MIME_TYPES)} image")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserError(f"cannot read the figure {path}: {err.strerror or err}") from None
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def write_report(
    directory: str | Path,
    *,
    title: str,
    summary: Mapping[str, Any],
    config: Mapping[str, Any],
    images: Sequence[tuple[str, str | Path]],
    cards: Sequence[tuple[str, Mapping[str, Any]]] = (),
    tables: Sequence[tuple[str, Sequence[str], Sequence[Sequence[Any]]]] = (),
) -> Path:
    """Write `directory/index.html` (creating the directory) and return its path.

    summary and config are shown as tables (nested config keys become dotted names), and so is
    each of `cards` (title, mapping) beside them; `tables` (caption, header, rows) are tables with
    columns, after them; images are (caption, file) pairs, embedded in order as numbered figures.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    figures = []
    contents = []
    for number, (caption, image) in enumerate(images, start=1):
        anchor = f"figure-{number}"
        escaped = html.escape(caption)
        figures.append(
            f'<figure id="{anchor}">\n<img src="{_data_uri(Path(image))}" alt="{escaped}">\n'
            f"<figcaption><b>Figure {number}.</b> {escaped}</figcaption>\n</figure>"
        )
        contents.append(f'<li><a href="#{anchor}">{escaped}</a></li>')
    nav = f"<nav>\n<h2>Figures</h2>\n<ol>\n{''.join(contents)}\n</ol>\n</nav>" if contents else ""
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>{CSS}</style>
</head>
<body>
<header><div class="wrap">
<h1>{html.escape(title)}</h1>
<p>report written by dxnn_db {html.escape(__version__)}</p>
</div></header>
<main>
<section class="tables">
<div class="card">
<h2>Summary</h2>
{_table(summary)}
</div>
{"".join(f'<div class="card"><h2>{html.escape(t)}</h2>{_table(v)}</div>' for t, v in cards)}
<div class="card">
<h2>Configuration</h2>
{_table(config)}
</div>
</section>
{"".join(_columns(caption, header, rows) for caption, header, rows in tables)}
{nav}
{"".join(figures)}
</main>
</body>
</html>
"""
    path = directory / "index.html"
    path.write_text(page, encoding="utf-8")
    return path
