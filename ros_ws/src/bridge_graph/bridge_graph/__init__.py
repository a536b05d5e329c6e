"""The bridge graph's contract (`bridge_graph.contract`): the facts every node shares."""
