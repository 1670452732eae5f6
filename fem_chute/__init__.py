"""fem_chute: steady dense granular flow down an inclined plane (Kumaran 2008)."""
