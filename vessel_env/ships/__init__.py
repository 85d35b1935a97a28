"""The ship models: batched torch ports of Fossen's MSS vessel models, and their common description."""
