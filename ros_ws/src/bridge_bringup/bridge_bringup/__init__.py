"""The bridge graph's system layer: scenarios, runner, node groups, simulated bags, CLIs."""
