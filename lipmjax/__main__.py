"""``python -m lipmjax``: the same as the ``lipmjax`` command (clean interruptions included,
:mod:`lipmjax.app.entry`)."""

from lipmjax.app.entry import run

run()
