"""The skid-steer family (003): the four-wheel robot's plant, controllers C1-C3, report."""
