"""Drake LeafSystems, one physical model per module."""
