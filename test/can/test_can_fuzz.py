"""Property-based tests (hypothesis) of the CAN decoders: the suite's small budget of the fuzz
targets in bench/fuzz_targets.py (``./run bench --only fuzz`` runs them with a large one)."""

from bench.fuzz_targets import TARGETS

test_can_decode = TARGETS["can_decode"].test(300)
test_bridge_encoder_stream = TARGETS["bridge_encoder_stream"].test(100)
test_pump_ecu_stream = TARGETS["pump_ecu_stream"].test(100)
test_command_sender = TARGETS["command_sender"].test(100)
test_candump_line = TARGETS["candump_line"].test(300)
