"""Morphostudio's engine, one package per pipeline stage.

Data flows one way: ``design`` → ``compiler`` → ``genome`` → ``fabrication`` →
``simulation`` → ``evolution``; ``jobs`` runs the long work and ``api`` serves it all.
"""
