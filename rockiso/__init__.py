"""rockiso: FMI co-simulation components of a QZS rocking vibration isolator."""

__version__ = "0.1.0"
