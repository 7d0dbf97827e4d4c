"""Obstacle fields and the 100 m range-sensor emulator node."""
