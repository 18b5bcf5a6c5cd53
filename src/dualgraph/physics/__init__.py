"""The physical model (paper Sec. II-III): scenario, generator, channel, decision, allocation, timeline and
control. Imports only numpy / scipy / networkx / cvxpy (no torch, no gymnasium)."""
