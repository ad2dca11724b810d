"""Property-based tests (hypothesis) of the log readers with mutated logs: a one-line error naming
the file (and line), or a table whose usable rows are right; never a traceback or a shifted column.
The suite's small budget of bench/fuzz_targets.py (``./run bench --only fuzz``: a large one)."""

from bench.fuzz_targets import TARGETS

test_csv_log = TARGETS["csv_log"].test(60)
test_candump_log = TARGETS["candump_log"].test(25)
test_rosbag_log = TARGETS["rosbag_log"].test(25)
