"""Evaluation: agents, the episode loop, and the results table."""
