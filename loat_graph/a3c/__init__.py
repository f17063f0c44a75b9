"""A3C: returns and losses as pure functions, a shared Adam, worker loops and the trainer."""
