"""The UAV Age-of-Information scenario and its views."""
