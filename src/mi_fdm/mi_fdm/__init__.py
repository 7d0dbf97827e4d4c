"""Nonlinear 6-DOF flight dynamics model of the ZOHD Drift, trim solver, linearization and the
simulator node.
"""
