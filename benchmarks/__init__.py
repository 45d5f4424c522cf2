"""Speed benchmark of fdi-gym against Gymnasium's CartPole (``python -m benchmarks``)."""
