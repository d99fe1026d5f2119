"""Outputs: summary JSON, CSV tables, plots, fields (written by rank 0 where serial)."""
