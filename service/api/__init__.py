"""The HTTP half of the service: the FastAPI app, its routes, dependencies, edge guards and schemas."""
