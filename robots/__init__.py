"""Robots: one description each, yielding a Pinocchio model and a MuJoCo plant that agree."""

from robots import actuators
from robots.catalogue import catalogue_table, load, names
from robots.conversions import StateMap
from robots.robot import HOME_KEY, Robot

__all__ = ["HOME_KEY", "Robot", "StateMap", "actuators", "catalogue_table", "load", "names"]
