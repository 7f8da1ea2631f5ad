"""Unbalanced networks in phase coordinates: the node equations and their solution."""
