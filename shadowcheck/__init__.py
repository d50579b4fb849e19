"""shadowcheck: how wrong are real-time shadows, and why."""

__version__ = "0.1.0"
