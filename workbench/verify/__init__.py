"""Independent verification: Pinocchio and PyBullet models built from the same description."""
