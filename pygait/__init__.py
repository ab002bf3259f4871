"""pygait: predictive human gait simulation (plant + end-point MPC)."""

__version__ = "0.1.0"
