"""tacdata: teleop recordings with tactile sensors to LeRobot v3.0 visuo-tactile datasets."""

import warnings

# LeRobot 0.4.4 imports torchvision's video API, whose deprecation notice would print on every
# check/view/phases/train run; tacdata decodes with PyAV and never uses that API.
warnings.filterwarnings(
    "ignore",
    message="The video decoding and encoding capabilities of torchvision are deprecated",
    category=UserWarning,
)

__version__ = "0.1.0"
__all__ = ["__version__"]
