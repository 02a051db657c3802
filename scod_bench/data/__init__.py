"""The dataset on disk: manifest helpers, download + verify, publish, the PyTorch dataset (no simulator)."""
