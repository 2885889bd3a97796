"""The suite's tiny sweep config, shared by the CLI, input and fuzz tests: 8 scenarios per method,
in one chunk of 8 over 4 s, the chunk program of tests/test_sweep.py's and
tests/test_sweep_scale.py's sweeps (the same horizon, chunk size and swept leaves), so that the
suite compiles it once. ``TINY_WITH.format(extra=...)`` appends lines to its [axes] table."""

TINY_WITH = """
[sweep]
name = "tiny"
methods = ["previous", "proposed"]
horizon = 4.0
output = "unused"
chunk_size = 8

[axes]
magnitude = [0.0, 20.0, 40.0, 60.0]
duration = [0.1]
onset = [2.0, 2.3]
{extra}
"""
TINY = TINY_WITH.format(extra="").rstrip("\n") + "\n"

# test_sweep.py's and test_explore.py's small sweep: 28 scenarios per method over the same
# horizon, chunk size and swept leaves, so the programs one file's sweep compiled and stored are
# loaded by the other. ``SMALL_WITH.format(extra=...)`` appends lines to its [axes] table.
SMALL_WITH = """
[sweep]
name = "small"
methods = ["previous", "proposed"]
horizon = 4.0
output = "unused"
chunk_size = 8

[axes]
magnitude = {{ start = 0.0, stop = 60.0, num = 7 }}
duration = [0.1, 0.2]
onset = [2.0, 2.3]
direction = ["toward_swing"]
{extra}
"""
SMALL = SMALL_WITH.format(extra="").rstrip("\n") + "\n"
