"""Robots the closed form has never seen, shared by the kinematics, dynamics and Pinocchio tests:
unequal legs for each architecture (l4a != l4b != l4c, a different l7 per leg)."""

UNEQUAL = {
    # l4a != l4b != l4c; l7 = (attachment - rail_origin) . e = 0.04, 0.055, 0.07 m (0.03, 0.06,
    # 0.045 m): the rail origins move along the rails
    "orthoglide": {"geometry": {"l4a": 0.29, "l4b": 0.31, "l4c": 0.335},
                   "legs": {"a": {"rail_origin": [0.0, 0.0, 0.0]},
                            "b": {"rail_origin": [0.0, -0.015, 0.0]},
                            "c": {"rail_origin": [0.0, 0.0, -0.03]}}},
    "1prrr-2prpar": {"geometry": {"l3a": 0.24, "l4a": 0.27, "l4b": 0.30, "l4c": 0.325},
                     "legs": {"a": {"rail_origin": [0.01, -0.2, -0.2]},
                              "b": {"rail_origin": [0.0, -0.02, 0.0]},
                              "c": {"rail_origin": [0.0, 0.0, -0.005]}}},
}
