"""Maneuver Automaton library, eq. 1 maneuver connections, Hybrid A* and Algorithm 1
(maneuver interruption), and the planner node.
"""
