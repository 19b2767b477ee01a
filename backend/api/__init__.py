"""The REST API: ``deps.py`` (dependencies), ``routes/<resource>.py``, ``main.py`` (router)."""
