"""Alembic environment and revisions of the mission service's schema."""
