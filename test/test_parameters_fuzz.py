"""Property-based tests (hypothesis) of parameter input: config YAML with keys dropped, added and of
any type (parameters.load_system), and ros2 param set values (the nodes' on-set validation).
The suite's small budget of bench/fuzz_targets.py (``./run bench --only fuzz``: a large one)."""

from bench.fuzz_targets import TARGETS

test_parameter_yaml = TARGETS["parameter_yaml"].test(100)
test_param_set = TARGETS["param_set"].test(300)
