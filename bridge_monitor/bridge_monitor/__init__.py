"""Monitor for the controlled bridge: running statistics, control power, output-only
identification, flutter margin; bag recorder, player and reports.
"""
