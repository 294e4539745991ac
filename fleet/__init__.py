"""fleet: distributed FCS-MPC formation collision avoidance for unmanned surface vehicles."""

__version__ = "0.1.0"
