"""htc-plan serve: the live profile designer (a FastAPI application, its page and its HTTP API)."""
