"""Optuna studies for the sb3-uav learners."""
