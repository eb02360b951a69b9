"""chahan: fried rice in a frying pan."""
