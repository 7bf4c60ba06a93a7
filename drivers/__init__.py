"""Sensor drivers: bus Protocols, frozen sample types and one module per chip.

Drivers receive their bus object and their clock; only :mod:`mavnav.drivers.linux` opens real devices.
"""
