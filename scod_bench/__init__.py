"""scod-bench: dataset and benchmark for sensory-commutativity object discovery."""

__version__ = "0.1.0"
