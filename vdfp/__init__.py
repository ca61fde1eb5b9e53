"""VDFP: Value Decomposition with Future Prediction (Tang et al., AAAI 2021), VD-DDPG and a DDPG baseline."""

__version__ = "0.1.0"
