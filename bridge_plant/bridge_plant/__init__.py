"""Bridge deck model, aerodynamics, buffeting wind, frequency-domain theory of the 1978 thesis,
time-domain plant, plant node and in-process simulator.
"""
