"""Solver declarations (effects, sections, series) and their runners."""
