"""Gather passes over cell-list neighbours (warpsph.neighbors): one module per pass, pair physics in @wp.func."""
