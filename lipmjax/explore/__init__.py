"""``lipmjax explore DIR [DIR ...]`` and ``lipmjax plot DIR --html``: the push maps in a browser.

:mod:`~lipmjax.explore.data` turns a sweep folder into the page's data (no JAX),
:mod:`~lipmjax.explore.page` writes the page (one HTML file, every script inlined: the
static export), :mod:`~lipmjax.explore.server` serves it and replays a clicked cell through
:func:`lipmjax.sweep.replay.replay_row`, the code path of ``lipmjax replay``.
"""
