"""The explorer's page: one HTML file with its data, its script and plotly.js inlined (no
network, no server needed to open it; no JAX)."""

from __future__ import annotations

import html
import importlib.util
from pathlib import Path

from lipmjax.explore.data import page_data, to_json

HERE = Path(__file__).parent
STYLE = """
body { font-family: system-ui, sans-serif; margin: 1em 2em; color: #222; }
h1 { font-size: 1.4em; margin-bottom: 0.2em; }
h2 { font-size: 1.1em; } h2 small { color: #777; font-weight: normal; }
.maps { display: grid; grid-template-columns: repeat(auto-fit, minmax(420px, 1fr)); gap: 0.5em; }
#sweeps.side { display: grid; column-gap: 0.8em; row-gap: 0.3em; align-items: start; }
#sweeps.side > section { display: contents; }
#sweeps.side h2 { margin: 0.3em 0 0 0; } #sweeps.side .caption { margin: 0; font-size: 0.9em; }
#gap h2 { color: #2166ac; }
#replays { display: grid; column-gap: 1em; align-items: start; }
.replay-col h3 { margin: 0.2em 0; font-size: 1em; }
/* the replay columns of several folders share their rows (subgrid), so that the same plot of
   each folder starts at the same height whatever the outcome table's height */
#replays.linked .replay-col { display: grid; grid-row: span 12; grid-template-rows: subgrid;
  align-content: start; row-gap: 0.3em; }
#replays.linked .replay-col > * { margin-top: 0; margin-bottom: 0; }
.caption { color: #333; } .notes, .shared-note { color: #555; font-size: 0.85em; }
.controls label { margin-right: 1.5em; } .slider { margin: 0.3em 0; }
.slider input { width: 18em; vertical-align: middle; }
#replay { border-top: 2px solid #ccc; margin-top: 1em; padding-top: 0.5em; }
.outcome { border-collapse: collapse; font-size: 0.85em; }
.outcome td, .outcome th { border: 1px solid #ccc; padding: 0.2em 0.4em; }
#replay-status[data-equal="true"] { color: #1a7f37; } #replay-status[data-equal="false"] { color: #b00; }
canvas { border: 1px solid #ddd; }
.rendered { display: flex; flex-wrap: wrap; gap: 0.5em; } .rendered figure { margin: 0; }
.rendered figcaption { font-size: 0.85em; color: #444; text-align: center; }
"""


def plotly_js() -> str:
    """plotly.js as shipped inside the plotly package (installed with lipmjax)."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("the plotly package is not installed: pip install plotly")
    path = Path(spec.origin).parent / "package_data" / "plotly.min.js"
    return path.read_text(encoding="utf-8")


def render(data: dict, title: str) -> str:
    """The page for ``data`` (:func:`lipmjax.explore.data.page_data`)."""
    script = (HERE / "explorer.js").read_text(encoding="utf-8")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><link rel="icon" href="data:,"><title>{html.escape(title)}</title>
<style>{STYLE}</style>
<script>{plotly_js()}</script>
</head><body data-ready="false">
<h1>{html.escape(title)}</h1>
<p id="mode"></p>
<div id="sweeps"></div>
<section id="replay"><h2 id="replay-title">No cell clicked yet</h2>
<p id="replay-status" data-state="idle"></p>
<p id="anim-controls"><button id="anim-play">play / pause</button> <input id="anim-time" type="range" min="0"
max="0" value="0" style="width: 30em"> (the animations of every replayed folder)</p>
<div id="replays"></div>
</section>
<script id="lipmjax-data" type="application/json">{to_json(data)}</script>
<script>{script}</script>
</body></html>
"""


def write_html(folder: Path, out: Path | None = None) -> Path:
    """``lipmjax plot DIR --html``: the maps of the sweep in ``folder`` as one self-contained
    HTML file (default ``folder/maps.html``); returns its path."""

    folder = Path(folder)
    data = page_data([folder], replay=False)
    out = Path(out) if out else folder / "maps.html"
    out.write_text(render(data, f"lipmjax maps: {data['sweeps'][0]['label']}"), encoding="utf-8")
    return out
