"""One router module per resource; each defines ``router`` (see ``backend/api/_app.py``'s
``ROUTERS`` for the order they are mounted in)."""
