"""Active tendon controllers: sensor operators, hydraulic servomechanism, safety limits, lifecycle
tendon node and activation supervisor.
"""
