"""Frequency responses, steady states and worst cases in a band; the filter's noise condition."""
