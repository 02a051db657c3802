"""Generation: SC-experiments, the labeller, procedural tuples, split plans, sharded generation and its writers."""
