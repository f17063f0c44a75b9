"""The study: every method side by side, aggregated over seeds with clustered-bootstrap intervals."""
