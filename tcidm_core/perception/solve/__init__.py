"""Solve: rigid alignment, the tool and arm models, and the model fits (silhouette, depth, joints)."""
