"""tacdata: teleop recordings with tactile sensors to LeRobot v3.0 visuo-tactile datasets."""

__version__ = "0.1.0"
__all__ = ["__version__"]
