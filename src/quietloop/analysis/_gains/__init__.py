"""Worst-case and certified gains over the box."""
