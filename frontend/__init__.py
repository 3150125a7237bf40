"""Morphostudio's front end: the Viser design studio (:mod:`frontend.studio`)."""
