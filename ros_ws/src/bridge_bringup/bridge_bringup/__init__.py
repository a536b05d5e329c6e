"""The bridge graph's system layer: scenarios, the graph runner, node groups, simulated bags, CLIs."""
