"""The task library (paper §4.1): hole shapes, their geometry and clearance, and how alike two
shapes are (the turning-function distance of §3.3)."""
