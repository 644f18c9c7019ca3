"""The D3Q19 lattice Boltzmann solver (section 2.3 of the paper). Not implemented yet: its
scenes are declared and validated so that campaigns can be planned."""
