"""Figures of the campaign, the sweeps and the risk dial, and the dial widget."""
