"""wdail_np: WDAIL (Zhang et al., DDCLS 2020), GAIL and BC in numpy, every gradient by hand."""
__version__ = "0.1.0"
