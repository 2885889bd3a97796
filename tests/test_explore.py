"""The maps' texts and lines (a synthetic table with the per-cell physical limit), the model
gap's reasons, and the explorer in a real headless Chromium: a click on a cell replays its push
and shows the stored row's outcome; the static export opened from disk draws the same maps."""

from __future__ import annotations

import os
import shutil
import threading
import time

import numpy as np
import pandas as pd
import pytest
from tiny_sweep import SMALL

from lipmjax.app.cli import main as cli_main
from lipmjax.scenarios import mapinfo
from lipmjax.viz import figure_pool

# the second folder of the side-by-side test: the same pushes with other gains
OTHER_GAINS = ["--set", "params.proposed.k_p=40", "--set", "params.previous.kp=1000"]
# a cells-mode sweep (counts per cell, no row per scenario) of 3 jittered replicas per cell,
# with forces near the fall boundary so that some cells hold both labels; its twin with
# table = "scenarios" holds the rows `lipmjax replay` replays
CELLS = SMALL.replace("chunk_size = 8\n", 'chunk_size = 8\nreplicas = 3\ntable = "cells"\n').replace(
    "magnitude = { start = 0.0, stop = 60.0, num = 7 }",
    "magnitude = { start = 10.0, stop = 40.0, num = 7 }") + """
[jitter]
onset = 0.05
com_pos = 0.01
"""
SERVER_START_S = 30  # [s] the explorer's server answers within this (imports included)
BROWSER_WAIT_MS = 240_000  # [ms] a replay: the first one loads and compiles the chunk program


def _chromium() -> str | None:
    """The system's Chromium (the README's test block installs it with apt-get)."""
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))
                 if p), None)


def _synthetic(limit: bool = True) -> pd.DataFrame:
    """A cells table of two methods over impulse x onset phase x duration, one push per cell;
    ``limit``: with the per-cell limit, 3 + 2 * phase N s (not depending on the duration)."""
    rows = []
    for method, top in (("previous", 1.5), ("proposed", 2.5)):
        for impulse in (0.0, 1.0, 2.0, 3.0, 4.0):
            for phase in (0.0, 0.5):
                for duration in (0.1, 0.2):
                    rows.append({"method": method, "impulse": impulse, "onset_phase": phase,
                                 "duration": duration, "magnitude": impulse / duration,
                                 "direction": "toward_swing", "n": 1,
                                 "no_fall": int(impulse < top), "limit_impulse": 3.0 + 2 * phase})
    df = pd.DataFrame(rows)
    return df if limit else df.drop(columns="limit_impulse")


def _texts(fig) -> str:
    from matplotlib.text import Text

    return "\n".join(t.get_text() for t in fig.findobj(Text))


def test_limit_lines_follow_the_limit_column_per_method():
    df = _synthetic()
    lines = mapinfo.limit_lines(df, "onset_phase", "impulse", ["previous", "proposed"])
    assert lines["reason"] == ""
    line = lines["lines"]["proposed"]
    assert line["along"] == "x"
    np.testing.assert_array_equal(line["t"], [0.0, 0.5])
    np.testing.assert_array_equal(line["mean"], [3.0, 4.0])
    # in force units on a force map: the limit over each duration, averaged over the onsets
    force = mapinfo.limit_lines(df, "magnitude", "duration", ["previous"])["lines"]["previous"]
    assert force["along"] == "y"
    np.testing.assert_allclose(force["mean"], [3.5 / 0.1, 3.5 / 0.2])
    np.testing.assert_allclose(force["min"], [30.0, 15.0])
    assert "no limit_impulse column" in mapinfo.limit_lines(
        _synthetic(limit=False), "onset_phase", "impulse", ["previous"])["reason"]
    assert "neither map axis is a push strength" in mapinfo.limit_lines(
        df, "onset_phase", "duration", ["previous"])["reason"]


def test_maps_explain_themselves():
    """The PNG map of a synthetic table: the limit drawn where the table has it (and said
    missing where not), every line in the legend, a line off the plot listed with its value,
    what a cell averages over, a discrete colour bar for one push per cell."""
    from lipmjax.viz import plotting

    methods = ["previous", "proposed"]
    bound = {"r_max": 0.036, "l_max": 0.242, "t_min": 0.1, "icp_offset": 0.02,
             "impulse_inf": 40.0, "impulse_1step": 1.2}  # the any-step line lies off the plot
    fig = plotting.plot_fall_maps(_synthetic(), "onset_phase", "impulse", methods, "title",
                                  bound)
    ax = fig.axes[0]
    limit = [ln for ln in ax.get_lines() if ln.get_label().startswith(mapinfo.LIMIT_LABEL)]
    assert len(limit) == 1
    np.testing.assert_array_equal(limit[0].get_ydata(), [3.0, 4.0])
    legend = [t.get_text().replace("\n", " ") for t in fig.legends[0].get_texts()]  # wrapped
    assert legend[0] == plotting.BOUNDARY_LABEL
    assert mapinfo.LIMIT_LABEL in legend
    off = [t for t in legend if "any steps" in t]
    assert len(off) == 1 and off[0].endswith("J = 40.00 N s [off the plot]"), legend
    assert any("1-step" in t and "off the plot" not in t for t in legend), legend
    text = _texts(fig)
    assert "averaged over duration 0.1, 0.2 s" in text, text
    cbar = fig.axes[len(methods) + 1]  # the maps' axes first, then their colour bars
    # two pushes per cell (the two durations): the three fractions they can give
    assert [t.get_text() for t in cbar.get_yticklabels()] == ["0/2", "1/2", "2/2"]
    plotting.plt.close(fig)

    df = _synthetic(limit=False)
    fig = plotting.plot_fall_maps(df[df["duration"] == 0.1], "onset_phase", "impulse", methods,
                                  where={"duration": 0.1})
    assert not any(ln.get_label().startswith(mapinfo.LIMIT_LABEL) for ln in fig.axes[0].get_lines())
    text = _texts(fig)
    assert "physical limit (ideal controller): not drawn, the table has no limit_impulse column" \
        in text
    assert "(one push per cell: 0 or 1); at duration 0.1 s" in text, text
    cbar = fig.axes[len(methods) + 1]
    assert [t.get_text() for t in cbar.get_yticklabels()] == ["falls", "recovers"]
    plotting.plt.close(fig)


def test_map_legend_fits_the_figure_and_merges_a_line_off_every_panel():
    """A physical limit above the map on both panels, at a different value per method, is one
    legend entry with the range over both; every legend label (the long reference lines
    wrapped), the caption, the notes and the colour bars' labels lie inside the figure, two
    panels wide or one, a push per cell or more."""
    from lipmjax.viz import plotting

    df = _synthetic()
    df["limit_impulse"] = np.where(df["method"] == "previous", 9.0, 11.0) + df["onset_phase"]
    bound = {"r_max": 0.036, "l_max": 0.242, "t_min": 0.1, "icp_offset": 0.02,
             "impulse_inf": 40.0, "impulse_1step": 41.0}
    fig = plotting.plot_fall_maps(df, "onset_phase", "impulse", ["previous", "proposed"],
                                  "title", bound)
    legend = [t.get_text().replace("\n", " ") for t in fig.legends[0].get_texts()]  # wrapped
    limit = [t for t in legend if t.startswith(mapinfo.LIMIT_LABEL)]
    assert limit == [f"{mapinfo.LIMIT_LABEL} [off the plot: 9 .. 11.5]"], legend
    plotting.plt.close(fig)
    one = df[df["duration"] == 0.1]  # one push per cell: named colours on the bars
    for methods, table in ((["previous", "proposed"], df), (["previous"], df),
                           (["previous", "proposed"], one)):
        fig = plotting.plot_fall_maps(table, "onset_phase", "impulse", methods, "title", bound)
        fig.canvas.draw()
        box = fig.bbox
        bars = [t for ax in fig.axes for t in (ax.yaxis.label, *ax.get_yticklabels())]
        for text in [*fig.legends[0].get_texts(), *fig.texts, *bars]:  # caption, notes, bars
            extent = text.get_window_extent()
            assert extent.x0 >= box.x0 - 1 and extent.x1 <= box.x1 + 1, text.get_text()
        plotting.plt.close(fig)


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("explore")
    (tmp / "small.toml").write_text(SMALL)
    out = tmp / "out"
    assert cli_main(["sweep", str(tmp / "small.toml"), "--out", str(out), "--no-progress",
                     "--devices", "0"]) == 0
    return out


@pytest.fixture(scope="module")
def other_gains(small_sweep):
    out = small_sweep.parent / "other_gains"
    assert cli_main(["sweep", str(small_sweep.parent / "small.toml"), "--out", str(out),
                     "--no-progress", "--devices", "0", *OTHER_GAINS]) == 0
    return out


@pytest.fixture(scope="module")
def cells_sweeps(small_sweep):
    """(the cells-mode folder, its scenarios-mode twin)."""
    tmp = small_sweep.parent
    (tmp / "cells.toml").write_text(CELLS)
    out = (tmp / "cells", tmp / "cells_rows")
    for folder, table in zip(out, ("cells", "scenarios")):
        assert cli_main(["sweep", str(tmp / "cells.toml"), "--out", str(folder), "--no-progress",
                         "--devices", "0", "--set", f"sweep.table={table}"]) == 0
    assert not (out[0] / "results.parquet").exists()
    return out


def test_gap_says_why_a_map_is_missing(small_sweep, tmp_path, monkeypatch):
    from lipmjax.sweep import gap

    full = gap.load_labels

    def one_timing(folder):  # the sweeps of one duration and one onset
        df = full(folder)
        return df[(df["duration"] == 0.1) & (df["onset"] == 2.0)].reset_index(drop=True)

    monkeypatch.setattr(gap, "load_labels", one_timing)
    lines = []
    gap.write_gap(small_sweep, small_sweep, tmp_path / "gap", log=lines.append,
                  draw=figure_pool.draw)
    assert "gap map onset x impulse: not drawn, the sweeps have one onset (2 s); drawn over " \
        "duration as one column instead" in lines, lines
    assert (tmp_path / "gap" / "gap_duration_impulse.png").stat().st_size > 5000


def test_explore_refuses_a_folder_without_a_sweep(tmp_path, capsys):
    assert cli_main(["explore", str(tmp_path), "--no-browser"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"lipmjax: error: '{tmp_path}' is not a sweep folder (no manifest.json): give "
                   "the output folder of a `lipmjax sweep` run"), err
    assert cli_main(["plot", str(tmp_path), "--html"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lipmjax: error: ") and "manifest.json" in err and err.count("\n") == 1


def _serve(folders):
    """The explorer's server for ``folders`` on a free port, in a thread; (url, server)."""
    from lipmjax.explore.server import bind, create_app, serve

    sock = bind("127.0.0.1", 0)
    server = serve(create_app(folders), sock)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
    deadline = time.monotonic() + SERVER_START_S
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "the server did not start"
        time.sleep(0.05)
    return url, server, thread


def _open(page, url, errors, folders: int = 1):
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.set_default_timeout(BROWSER_WAIT_MS)
    page.goto(url, timeout=BROWSER_WAIT_MS)
    page.wait_for_selector("body[data-ready=true]", timeout=BROWSER_WAIT_MS)
    # every map is drawn: one plotly heatmap per method and the difference, in every folder
    for si in range(folders):
        for panel in ("map-0", "map-1", "map-diff"):
            assert page.locator(f"#sweep-{si} .{panel} .hm").count() == 1, (si, panel)
        assert page.locator(f"#sweep-{si} .map-0 .contour").count() == 1  # the 0.5 boundary


def _click_cell(page, panel: str, fx: float, fy: float, sweep: int | None = 0):
    """Click at (fx, fy) of the plot area of map ``panel`` of folder ``sweep`` (None: of the
    gap maps), from its top left corner."""
    where = "#gap" if sweep is None else f"#sweep-{sweep}"
    loc = page.locator(f"{where} .{panel} .nsewdrag").first
    loc.scroll_into_view_if_needed()
    box = loc.bounding_box()
    page.mouse.click(box["x"] + box["width"] * fx, box["y"] + box["height"] * fy)


def _trace(page, selector: str, i: int = 0) -> dict:
    return page.evaluate(f"(() => {{ const t = document.querySelector('{selector}').data[{i}]; "
                         "return {z: t.z, colorscale: t.colorscale, zmin: t.zmin, zmax: t.zmax, "
                         "x: t.x, y: t.y, text: t.text}; })()")


def _fraction(rows: pd.DataFrame, method: str, where: dict | None = None) -> np.ndarray:
    """The no-fall fraction of each (duration, magnitude) cell of ``method``'s rows."""
    d = rows[rows["method"] == method]
    for col, value in (where or {}).items():
        d = d[np.isclose(d[col], value)]
    return (~d["fell"]).groupby([d["duration"], d["magnitude"]]).mean().unstack().to_numpy()


def _check_replayed(page, column: str, rows: pd.DataFrame, scenario: int):
    """The outcome shown in ``column`` for every method is the stored row's."""
    for method in ("previous", "proposed"):
        stored = rows[(rows["method"] == method) & (rows["scenario"] == scenario)
                      & (rows["replica"] == 0)].iloc[0]
        row = page.locator(f"{column} .outcome tr[data-method={method}]")
        assert row.get_attribute("data-equal") == "true"
        shown = {c: row.locator(f".replayed-{c}").get_attribute("data-value")
                 for c in ("fell", "criterion", "steps", "peak_icp_out")}
        assert shown["fell"] == str(bool(stored["fell"])).lower()
        assert shown["criterion"] == stored["criterion"]
        assert int(shown["steps"]) == int(stored["steps"])
        assert float(shown["peak_icp_out"]) == float(stored["peak_icp_out"])


@pytest.mark.timeout(600)
def test_explorer_in_a_browser_replays_the_clicked_cell(small_sweep, other_gains, tmp_path):
    """Two folders of the same pushes (default gains, other gains) side by side: the same
    axes and colour scales, one set of sliders for both, the gap map of ``lipmjax gap``'s
    definition between them, and a click replaying the same cell in both folders; then the
    static export of one folder opened from disk."""
    chromium = _browser_or_skip()
    from playwright.sync_api import sync_playwright

    from lipmjax.explore.page import plotly_js, write_html
    from lipmjax.sweep import gap

    rows = pd.read_parquet(small_sweep / "results.parquet")
    other = pd.read_parquet(other_gains / "results.parquet")
    # lipmjax gap's own table and summary of the two folders (its functions, not the page's)
    summary = gap.write_gap(small_sweep, other_gains, tmp_path / "gap", log=lambda _: None)
    joined = pd.read_parquet(tmp_path / "gap" / "gap.parquet")
    assert 0 < summary["all"]["agree"] < 1  # the gains change some labels, not all
    url, server, thread = _serve([small_sweep, other_gains])
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            errors: list[str] = []
            _open(page, url, errors, folders=2)
            # side by side: the same map of each folder in one row, the gap map beside them
            a = page.locator("#sweep-0 .map-0").bounding_box()
            b = page.locator("#sweep-1 .map-0").bounding_box()
            g = page.locator("#gap .gap-0").bounding_box()
            assert a["y"] == b["y"] == g["y"], (a, b, g)
            assert a["x"] + a["width"] <= b["x"] and b["x"] + b["width"] <= g["x"], (a, b, g)
            # one set of controls: the first folder's, spanning both
            assert page.locator("#sweep-1 .controls").count() == 0
            assert page.locator("#sweep-0 .controls input[type=range]").count() == 2
            for m, method in enumerate(("previous", "proposed")):
                ta, tb = (_trace(page, f"#sweep-{si} .map-{m}") for si in (0, 1))
                assert ta["colorscale"] == tb["colorscale"] and ta["zmin"] == tb["zmin"] == 0
                assert ta["x"] == tb["x"] and ta["y"] == tb["y"]
                np.testing.assert_allclose(np.array(ta["z"], float), _fraction(rows, method))
                np.testing.assert_allclose(np.array(tb["z"], float), _fraction(other, method))
                # the gap map: per cell the share of pushes whose labels agree, from gap.parquet
                d = joined[joined["method"] == method]
                want = d.groupby(["duration", "magnitude"])["agree"].mean().unstack().to_numpy()
                np.testing.assert_allclose(np.array(_trace(page, f"#gap .gap-{m}")["z"], float),
                                           want)
                shown = float(page.get_attribute(f"#gap .gap-{m}", "data-agree"))
                assert shown == pytest.approx(summary[method]["agree"], abs=1e-12)
                assert f"{method} {summary[method]['agree'] * 100:.4g} %" in page.inner_text(
                    "#gap-note")
            # the onset slider at its second value slices both folders' maps and the gap
            page.locator("#sweep-0 input[data-axis=onset]").fill("1")
            for si, table in ((0, rows), (1, other)):
                assert "at onset 2.3 s" in page.inner_text(f"#sweep-{si} .caption")
                np.testing.assert_allclose(np.array(_trace(page, f"#sweep-{si} .map-1")["z"],
                                                    float),
                                           _fraction(table, "proposed", {"onset": 2.3}))
            d = joined[(joined["method"] == "proposed") & np.isclose(joined["onset"], 2.3)]
            want = d.groupby(["duration", "magnitude"])["agree"].mean().unstack().to_numpy()
            np.testing.assert_allclose(np.array(_trace(page, "#gap .gap-1")["z"], float), want)
            page.locator("#sweep-0 input[data-axis=onset]").fill("-1")
            # force x duration: the closed-form references are drawn (J / duration) and
            # explained under the maps, and every legend entry fits inside its map
            for si in (0, 1):
                names = page.evaluate(f"document.querySelector('#sweep-{si} .map-0').data"
                                      ".map(t => t.meta)")
                assert sum(str(n).startswith("reference (closed form") for n in names) == 3
                notes = page.inner_text(f"#sweep-{si} .notes")
                assert "Koolen" in notes and "not drawn" not in notes, notes
                for panel in ("map-0", "map-1"):
                    div = page.locator(f"#sweep-{si} .{panel}").bounding_box()
                    for entry in page.locator(f"#sweep-{si} .{panel} .legend .traces").all():
                        box = entry.bounding_box()
                        assert box["x"] + box["width"] <= div["x"] + div["width"] + 1, (si, panel)
            # force x duration (the config's first map); the cell at 3/4 of the force axis
            _click_cell(page, "map-1", 0.7, 0.25)
            page.wait_for_selector("#replay-status[data-state=done]", timeout=BROWSER_WAIT_MS)
            assert page.get_attribute("#replay-status", "data-equal") == "true"
            scenario = int(page.get_attribute("#replay-status", "data-scenario"))
            # the same cell replayed in both folders, each equal to its own stored row
            for si, table in ((0, rows), (1, other)):
                column = f"#replay-{si}"
                assert page.get_attribute(column, "data-state") == "done"
                assert int(page.get_attribute(column, "data-scenario")) == scenario
                _check_replayed(page, column, table, scenario)
                assert page.locator(f"{column} .time-plot .scatterlayer .trace").count() > 10
                assert page.locator(f"{column} .loci-plot .scatterlayer .trace").count() > 4
                assert int(page.get_attribute(f"{column} canvas.anim", "data-frames")) == 400
                assert not page.locator(f"{column} canvas.rigid").is_visible()  # point mass
            # the push that was replayed is the cell's: force 40 N (5th of 7), 0.2 s
            assert rows.loc[rows["scenario"] == scenario, "magnitude"].iloc[0] == 40.0
            assert rows.loc[rows["scenario"] == scenario, "duration"].iloc[0] == 0.2
            # a click on the gap map replays its cell in both folders too: 20 N, 0.1 s
            _click_cell(page, "gap-0", 0.36, 0.75, sweep=None)
            page.wait_for_function("document.querySelector('#replay-status').dataset.scenario "
                                   f"!== '{scenario}' && document.querySelector("
                                   "'#replay-status').dataset.state === 'done'",
                                   timeout=BROWSER_WAIT_MS)
            clicked = int(page.get_attribute("#replay-status", "data-scenario"))
            push = rows[rows["scenario"] == clicked].iloc[0]
            assert (push["magnitude"], push["duration"]) == (20.0, 0.1), push
            for si, table in ((0, rows), (1, other)):
                _check_replayed(page, f"#replay-{si}", table, clicked)
            assert errors == []

            # the static export of a copy whose cells table carries the per-cell limit (the
            # column of the limits issue, synthetic here: 2.5 N s everywhere)
            folder = tmp_path / "with_limit"
            shutil.copytree(small_sweep, folder, ignore=shutil.ignore_patterns("parts"))
            cells = pd.read_parquet(folder / "cells.parquet")
            cells.assign(limit_impulse=2.5).to_parquet(folder / "cells.parquet", index=False)
            html = write_html(folder, tmp_path / "maps.html")
            text = html.read_text()
            assert "<script src" not in text.replace(plotly_js(), "")  # every script inlined
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            static_errors: list[str] = []
            _open(page, html.as_uri(), static_errors)
            traces = page.evaluate("document.querySelector('#sweep-0 .map-0').data"
                                   ".map(t => [t.name, t.x, t.y])")
            limit = [t for t in traces if t[0] == mapinfo.LIMIT_LABEL]
            assert len(limit) == 1  # force x duration: 2.5 N s / duration, over the duration
            np.testing.assert_allclose(limit[0][1], [25.0, 12.5])
            np.testing.assert_allclose(limit[0][2], [0.1, 0.2])
            hover = page.evaluate("document.querySelector('#sweep-0 .map-0').data[0].text[1][4]")
            assert "physical limit (ideal controller): 12.5 N; this push: 320 % of it" in hover, hover
            _click_cell(page, "map-1", 0.7, 0.25)
            page.wait_for_selector("#replay-status[data-state=stored]", timeout=10_000)
            row = page.locator("#replay-0 .outcome tr[data-method=proposed]")
            stored = rows[(rows["method"] == "proposed") & (rows["scenario"] == scenario)]
            assert row.locator(".stored-fell").inner_text() == str(bool(stored["fell"].iloc[0])).lower()
            assert static_errors == []
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def _browser_or_skip() -> str:
    chromium = _chromium()
    if chromium is None and os.environ.get("CI"):  # .ci/run installs it: it must run there
        pytest.fail("no Chromium on PATH in CI: .ci/run's apt-get install chromium failed")
    if chromium is None:
        pytest.skip("no Chromium on PATH (chromium / chromium-browser): the README's test "
                    "block installs it with apt-get install chromium")
    return chromium


@pytest.mark.timeout(600)
def test_explorer_of_a_cells_mode_sweep(cells_sweeps):
    """A cells-mode sweep (3 jittered replicas per cell, counts only): the map is explorable
    (the counts per cell, the onset slider), and a click replays the cell's representative
    push (replica 0 of the cell's scenario) for both methods: the outcome shown is the one
    `lipmjax replay` gives for that scenario from the same sweep run with rows, and the page
    checks the replayed label against the cell's counts."""
    import contextlib
    import io
    import json

    from playwright.sync_api import sync_playwright

    chromium = _browser_or_skip()
    folder, twin = cells_sweeps
    cells = pd.read_parquet(folder / "cells.parquet")
    # the cell clicked below: force 25 N, 0.1 s at onset 2.3 s, where replicas disagree
    hit = cells[(cells["magnitude"] == 25.0) & (cells["duration"] == 0.1)
                & (cells["onset"] == 2.3)]
    assert sorted(hit["no_fall"]) == [2, 2] and set(hit["n"]) == {3}, hit
    scenario = int(hit["scenario"].iloc[0])
    url, server, thread = _serve([folder])
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            errors: list[str] = []
            _open(page, url, errors)
            assert "3 jittered replicas" in page.inner_text("#sweep-0 .caption")
            page.locator("#sweep-0 input[data-axis=onset]").fill("1")
            assert "at onset 2.3 s" in page.inner_text("#sweep-0 .caption")
            for m, method in enumerate(("previous", "proposed")):
                d = cells[(cells["method"] == method) & (cells["onset"] == 2.3)]
                want = (d["no_fall"] / d["n"]).groupby([d["duration"], d["magnitude"]]).mean()
                np.testing.assert_allclose(
                    np.array(_trace(page, f"#sweep-0 .map-{m}")["z"], float),
                    want.unstack().to_numpy())
            hover = _trace(page, "#sweep-0 .map-0")["text"][0][3]  # 0.1 s, 25 N
            assert "recovered 2 of 3 pushes" in hover, hover
            _click_cell(page, "map-0", 0.5, 0.75)
            page.wait_for_selector("#replay-status[data-state=done]", timeout=BROWSER_WAIT_MS)
            assert int(page.get_attribute("#replay-status", "data-scenario")) == scenario
            # nothing stored to compare bit for bit (counts only): the page does not claim so
            assert page.get_attribute("#replay-status", "data-equal") == "n/a"
            assert "cells mode" in page.inner_text("#replay-status")
            for method in ("previous", "proposed"):
                row = page.locator(f"#replay-0 .outcome tr[data-method={method}]")
                assert row.get_attribute("data-consistent") == "true"
                assert "the cell: 2 of 3 recovered" in row.inner_text()
                shown = {c: row.locator(f".replayed-{c}").get_attribute("data-value")
                         for c in ("fell", "criterion", "steps", "peak_icp_out", "fall_time")}
                buf = io.StringIO()
                with contextlib.redirect_stdout(buf):
                    rc = cli_main(["replay", str(twin), "--json", "--where", f"method={method}",
                                   f"scenario={scenario}", "replica=0"])
                record = json.loads(buf.getvalue())
                assert rc == 0 and record["equal"], record  # the twin's stored row, too
                out = record["outcome"]
                assert shown["fell"] == str(out["fell"]).lower()
                assert shown["criterion"] == out["criterion"]
                assert int(shown["steps"]) == out["steps"]
                assert float(shown["peak_icp_out"]) == out["peak_icp_out"]
                assert (shown["fall_time"] == "null") == (out["fall_time"] is None)
                if out["fall_time"] is not None:
                    assert float(shown["fall_time"]) == out["fall_time"]
            assert int(page.get_attribute("#replay-0 canvas.anim", "data-frames")) == 400
            assert errors == []
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def _mujoco_trace(n: int = 300):
    """A short MuJoCo C rollout of the package's robot (dropped from 5 cm above the floor, the
    servos bending its knees, a lateral push on the torso at ticks 100-109): its qpos per step,
    as MjxTrace records them, and MuJoCo's own body positions of those steps."""
    import mujoco

    from lipmjax.backends.mjx import load_model

    m = load_model()
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[2] += 0.05  # the soles above the floor
    body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
    geom = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in m.actuator_trnid[:, 0]]
    bend = np.array([{"knee": 0.8, "hip_pitch": -0.4, "ankle_pitch": -0.4}.get(
        j.split("_", 1)[1], 0.0) for j in joints])  # [rad] the servos' final references
    qpos, want = [], {"pelvis": [], "left_knee": [], "right_ankle": [], "left_heel": [],
                      "com": []}
    for t in range(n):
        d.ctrl[:] = bend * min(t / 150, 1.0)
        d.xfrc_applied[body("torso"), 1] = 20.0 if 100 <= t < 110 else 0.0
        mujoco.mj_forward(m, d)
        qpos.append(d.qpos.copy())
        want["pelvis"].append(d.xpos[body("torso")].copy())
        want["left_knee"].append(d.xpos[body("l_shank")].copy())
        want["right_ankle"].append(d.xpos[body("r_foot")].copy())
        want["left_heel"].append(d.geom_xpos[geom("l_sole_bl")].copy())
        want["com"].append(d.subtree_com[body("torso")].copy())
        mujoco.mj_step(m, d)
    return np.array(qpos), {k: np.array(v) for k, v in want.items()}


def test_rigid_stick_figure_from_a_mujoco_trace():
    """The rigid robot's frames of the explorer: the body positions that
    lipmjax.explore.rigid computes from recorded physics states (qpos, as MjxTrace records
    them) are those MuJoCo had at each step of a short MuJoCo C rollout (the robot dropped
    from above the floor, the servos bending its knees, a lateral push on the torso)."""
    import mujoco

    from lipmjax.backends.mjx import load_model
    from lipmjax.explore import rigid

    m = load_model()
    body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
    qpos, want = _mujoco_trace()
    assert np.ptp(qpos[:, 1]) > 1e-3 and np.ptp(qpos[:, 2]) > 2e-2  # pushed, crouched
    pts = rigid.body_points(qpos)
    for name, values in want.items():
        np.testing.assert_allclose(pts[name], values, rtol=0, atol=1e-12,
                                   err_msg=name)
    # the figure's links are the model's segments: thigh and shank lengths from the MJCF
    for side, s in (("left", "l"), ("right", "r")):
        thigh = np.linalg.norm(pts[f"{side}_hip"] - pts[f"{side}_knee"], axis=1)
        shank = np.linalg.norm(pts[f"{side}_knee"] - pts[f"{side}_ankle"], axis=1)
        np.testing.assert_allclose(thigh, -m.body_pos[body(f"{s}_shank")][2], atol=1e-9)
        np.testing.assert_allclose(shank, -m.body_pos[body(f"{s}_foot")][2], atol=1e-9)
    frames = rigid.stick_frames(qpos[:5])
    assert set(frames["points"]) == {name for name, _, _ in rigid.POINTS} | {"com"}
    assert all(a in frames["points"] and b in frames["points"] for a, b in frames["links"])
    assert np.shape(frames["points"]["head"]) == (5, 3)
    with pytest.raises(ValueError, match=r"qpos of shape \(5, 16\): expected \(ticks, 17\)"):
        rigid.body_points(qpos[:5, :16])


@pytest.mark.timeout(300)
def test_rigid_rendered_frames_show_the_robot_where_it_is():
    """MuJoCo's rendering of recorded states for the explorer (lipmjax.explore.rigid
    rendered_frames, through lipmjax.backends.mjx.render in a child process with EGL or
    OSMesa): one JPEG per ``stride`` ticks of each method, of the size asked; the camera faces
    the robot (looking along -x), so a robot moved to +y (its left) appears further right in
    the picture, as in the page's stick figure, and one moved up appears higher. Where no OpenGL context exists the answer is a note, not frames."""
    import base64
    import io

    from PIL import Image

    from lipmjax.backends.mjx import load_model, render
    from lipmjax.explore import rigid

    m = load_model()
    qpos = np.tile(np.asarray(m.qpos0), (9, 1))
    qpos[4:8, 1] += 0.08  # ticks 4-7: 8 cm to the robot's left (+y)
    qpos[8:, 2] += 0.06  # tick 8: 6 cm up
    out = rigid.rendered_frames({"a": qpos, "b": qpos[::-1]}, stride=4, size=(160, 120))
    if render.gl_backend() is None:
        assert "no OpenGL context" in out["note"] and "frames" not in out
        pytest.skip("no OpenGL backend (EGL / OSMesa) for MuJoCo's renderer here")
    assert out["stride"] == 4 and out["size"] == [160, 120] and out["gl"] in ("egl", "osmesa")
    assert [len(out["frames"][k]) for k in ("a", "b")] == [3, 3]  # ticks 0, 4, 8

    def picture(url):
        head, data = url.split(",", 1)
        assert head == "data:image/jpeg;base64"
        img = np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("L"), float)
        assert img.shape == (120, 160)
        return img

    def centre(img):
        """Column and row of the light grey robot against the dark background: the mean of the
        pixels brighter than the floor's far edge, in the picture's upper two thirds."""
        top = img[:80]
        ys, xs = np.nonzero(top > 140)
        return xs.mean(), ys.mean()

    a = [centre(picture(u)) for u in out["frames"]["a"]]
    assert a[1][0] > a[0][0] + 5  # moved to +y: further right (columns grow to the right)
    assert a[2][1] < a[0][1] - 3  # moved up: higher (rows grow downwards)
    b = [centre(picture(u)) for u in out["frames"]["b"]]  # the reversed states: tick 8 first
    np.testing.assert_allclose(b[0], a[2], atol=0.5)


@pytest.mark.timeout(600)
def test_explorer_draws_the_rigid_robot(small_sweep):
    """The page's rigid-robot panes, which a rigid-body (MJX) sweep's replay fills: the
    answer of a real click on the point-mass sweep is given the rigid part that an MJX replay
    carries (lipmjax.explore.rigid: the stick figure and MuJoCo's rendered frames of the
    recorded states, here of a short MuJoCo C rollout; compiling an MJX rollout takes minutes
    on a CPU), and the page draws both on the shared time slider, with no error."""
    from playwright.sync_api import sync_playwright

    from lipmjax.backends.mjx import render
    from lipmjax.explore import rigid

    chromium = _browser_or_skip()
    qpos, _ = _mujoco_trace(120)
    stick = rigid.stick_frames(qpos)
    shown = rigid.rendered_frames({"previous": qpos, "proposed": qpos[::-1]})
    gl = render.gl_backend() is not None
    assert ("frames" in shown) == gl

    def with_rigid(route):
        try:  # the replay's first call compiles: as long as the page waits
            response = route.fetch(timeout=BROWSER_WAIT_MS)
            res = response.json()
            for entry in res["methods"].values():
                entry["rigid"] = stick
            res["rendered"] = shown
            route.fulfill(response=response, json=res)
        except Exception as err:  # noqa: BLE001 - reported by the test, not lost in playwright's log
            errors.append(f"route: {err!r}")
            route.abort()

    errors: list[str] = []
    url, server, thread = _serve([small_sweep])
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.route("**/api/replay", with_rigid)
            _open(page, url, errors)
            _click_cell(page, "map-0", 0.5, 0.5)
            page.wait_for_selector("#replay-status[data-state=done]", timeout=BROWSER_WAIT_MS)
            col = "#replay-0"
            assert page.locator(f"{col} canvas.rigid").is_visible()
            assert int(page.get_attribute(f"{col} canvas.rigid", "data-frames")) == 120
            note = page.inner_text(f"{col} .rendered-note")
            if not gl:
                assert "no OpenGL context" in note
                assert not page.locator(f"{col} .rendered").is_visible()
            else:
                assert "MuJoCo's rendering of the same states" in note, note
                imgs = page.locator(f"{col} .rendered img")
                assert imgs.count() == 2
                page.click("#anim-play")  # pause, then move the slider to tick 41
                page.locator("#anim-time").fill("41")
                for k, method in enumerate(("previous", "proposed")):
                    src = imgs.nth(k).get_attribute("src")
                    assert src == shown["frames"][method][41 // rigid.RENDER_STRIDE], method
                    assert imgs.nth(k).evaluate("(img) => img.complete && img.naturalWidth") \
                        == rigid.RENDER_SIZE[0]
            assert errors == []
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def test_free_port_is_refused_when_taken():
    from lipmjax.app.common import UsageError
    from lipmjax.explore.server import bind

    sock = bind("127.0.0.1", 0)
    port = sock.getsockname()[1]
    try:
        with pytest.raises(UsageError, match=f"--port {port}: cannot listen there"):
            bind("127.0.0.1", port)
    finally:
        sock.close()
