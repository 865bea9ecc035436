"""warpfly: butterfly swarms by the flight model of Anzai, Muraoka, Chiba & Saito (IPSJ Journal, 2000)."""

__version__ = "0.1.0"
