"""shipnav: estimate, simulate and close the loop on a quadrotor landing on a moving ship."""

__version__ = "0.1.0"
