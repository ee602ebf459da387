"""mocdqn: distributional multi-objective RL under the Expected Scalarized Return."""
__version__ = "0.1.0"
