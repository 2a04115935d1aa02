"""Figures of every stage and of the report: the top of the numerics (reads every layer, none reads it)."""
