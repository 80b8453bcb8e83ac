"""quadgen: multi-style quadruped locomotion from in-between motion generation."""
__version__ = "0.1.0"
